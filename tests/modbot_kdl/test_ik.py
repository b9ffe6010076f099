"""Numeric IK: the thesis' KDL NR baseline and the default solver; the UR5 model; the CLI."""
import argparse
import functools
import itertools
import json
import math
import os
import subprocess
import sys
import time

import numpy as np
import pytest

from modbot_description import shipped_configs
from modbot_kdl import ik
from modbot_kdl.ik_analytic import solve_analytic
from modbot_kdl.model import RobotModel

REPO = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
UR5 = os.path.join(REPO, "bench", "robots", "ur5.urdf")
TOL = 1e-5
BUDGET = 0.05      # a generous budget: the tests are about answers, not speed
solve = functools.partial(ik.solve, clock=time.process_time)   # budgets in CPU time: other processes take none of it


@pytest.fixture(scope="module")
def models():
    return {name: RobotModel.from_config(name) for name in shipped_configs()}


@pytest.fixture(scope="module")
def ur5():
    with open(UR5) as f:
        return RobotModel.from_urdf(f.read())


def our_error(model, q, T_target, position_only=False):
    """The 6-D error, computed here independently of ik.py: target frame, rotation vector."""
    T = model.fk(q)
    Rt = np.eye(3) if position_only else T_target[:3, :3]
    dp = Rt.T @ (T[:3, 3] - T_target[:3, 3])
    R = Rt.T @ T[:3, :3]
    angle = math.acos(max(-1.0, min(1.0, (np.trace(R) - 1) / 2)))
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]) / 2
    rot = w / np.linalg.norm(w) * angle if np.linalg.norm(w) > 1e-12 else np.zeros(3)
    return dp, rot, angle


def assert_honest(model, r, T_target, position_only=False):
    """The result is within limits and reports the errors that model.fk shows."""
    assert model.within_limits(r.q)
    dp, rot, angle = our_error(model, r.q, T_target, position_only)
    assert r.position_error == pytest.approx(np.linalg.norm(dp), abs=1e-12)
    assert r.error[:3] == pytest.approx(dp, abs=1e-12)
    if not position_only:
        assert r.orientation_error == pytest.approx(angle, abs=1e-7)
        if angle > 1e-6:
            assert r.error[3:] == pytest.approx(rot, abs=1e-7)
    ok = np.all(np.abs(dp) <= TOL) and (position_only or np.all(np.abs(rot) <= TOL + 1e-9))
    assert r.success == bool(ok)


# --- the UR5 model --------------------------------------------------------------------------

def standard_dh(q):
    d = [0.089159, 0, 0, 0.10915, 0.09465, 0.0823]
    a = [0, -0.425, -0.39225, 0, 0, 0]
    alpha = [math.pi / 2, 0, 0, math.pi / 2, -math.pi / 2, 0]
    T = np.eye(4)
    for i in range(6):
        ct, st, ca, sa = math.cos(q[i]), math.sin(q[i]), math.cos(alpha[i]), math.sin(alpha[i])
        T = T @ np.array([[ct, -st * ca, st * sa, a[i] * ct], [st, ct * ca, -ct * sa, a[i] * st],
                          [0, sa, ca, d[i]], [0, 0, 0, 1]])
    return T


def test_ur5_urdf_is_the_standard_dh_arm(ur5):
    assert ur5.n == 6 and ur5.base_link == "base_link" and ur5.tip_link == "tool0"
    assert ur5.joint_names[0] == "shoulder_pan_joint" and ur5.joint_names[-1] == "wrist_3_joint"
    assert ur5.lower == pytest.approx([-2 * math.pi] * 6) and ur5.upper == pytest.approx([2 * math.pi] * 6)
    rng = np.random.default_rng(3)
    for q in [np.zeros(6), [0, -math.pi / 2, 0, -math.pi / 2, 0, 0]] + list(rng.uniform(-6, 6, (5, 6))):
        assert ur5.fk(q) == pytest.approx(standard_dh(q), abs=1e-12)


# --- the default solver -------------------------------------------------------------------------

@pytest.mark.parametrize("name", shipped_configs())
def test_default_solver_on_random_reachable_targets(models, name):
    model = models[name]
    rng = np.random.default_rng(10)
    for _ in range(30):
        q = rng.uniform(model.lower, model.upper)
        T = model.fk(q)
        target = T if model.n >= 6 else T[:3, 3]      # n < 6: position targets (the default mode)
        r = solve(model, target, rng=rng, timeout=BUDGET)
        assert r.success, r.message
        assert r.mode == ("pose" if model.n >= 6 else "position")
        assert_honest(model, r, T, position_only=model.n < 6)


@pytest.mark.parametrize("name", ["arm_4dof", "arm_5dof"])
def test_full_poses_of_4_and_5_dof_arms(models, name):
    """FK of random q is a reachable full pose also for 4 and 5 joints (as Table 7.1 solves them)."""
    model = models[name]
    rng = np.random.default_rng(11)
    for _ in range(25):
        T = model.fk(rng.uniform(model.lower, model.upper))
        r = solve(model, T, mode="pose", rng=rng, timeout=BUDGET)
        assert r.success, r.message
        assert_honest(model, r, T)


def counting_clock():
    """A clock that advances by 1 per reading: the solver reads it once per run, so a timeout of N
    is a budget of about N solver runs, the same on any machine and at any load."""
    ticks = itertools.count()
    return lambda: float(next(ticks))


@pytest.mark.parametrize("seed, index", [(0, 787), (777, 299), (777, 776)])
def test_targets_the_5_ms_budget_missed_are_solved_with_one_run_per_start(models, seed, index):
    """arm_5dof targets that `bench/ik_bench.py --seed 0` / `--seed 777` missed within 5 ms (issue 18):
    most random starts end in a local minimum about 1e-3 from the pose. A start that stalls there is
    abandoned after its one LMA run (KDL's stationary-point stop) rather than after an NR polish and
    a second run, so 30 runs (fewer than 5 ms allow) solve each of them for every rng seed."""
    m = models["arm_5dof"]
    rng = np.random.default_rng(seed)                  # the bench's targets: FK of q uniform in the limits
    T = m.fk([ik.random_joints(m, rng) for _ in range(index + 1)][-1])
    runs = starts = 0
    for k in range(10):
        r = ik.solve(m, T, rng=k, timeout=30, clock=counting_clock())
        assert r.success, r.message
        assert_honest(m, r, T)
        runs, starts = runs + r.iterations, starts + r.restarts + 1
    assert runs / starts < 1.5                         # it was 2.5 to 3.3 runs per start


def test_position_mode_errors_are_along_base_link_axes(models):
    """Position mode ignores the target's orientation: its error is p − p_t in base_link's axes
    (what the solver minimises and the success criterion judges), also for the best try of a miss."""
    m = models["arm_6dof"]
    T = m.fk([0.3, -0.4, 0.9, 0.2, 0.7, -0.5])
    T[:3, 3] += (5.0, -3.0, 2.0)                        # out of reach
    T[:3, :3] = T[:3, :3] @ ik.rpy_matrix([0.4, 1.1, -0.7])
    r = ik.solve(m, T, mode="position", rng=0, timeout=BUDGET)
    assert not r.success
    assert r.error[:3] == pytest.approx(m.fk(r.q)[:3, 3] - T[:3, 3], abs=1e-12)
    assert r.position_error == pytest.approx(np.linalg.norm(r.error[:3]), abs=1e-12)


def test_ur5(ur5):
    rng = np.random.default_rng(12)
    for _ in range(25):
        T = ur5.fk(rng.uniform(ur5.lower, ur5.upper))
        r = solve(ur5, T, rng=rng, timeout=BUDGET)
        assert r.success, r.message
        assert_honest(ur5, r, T)


def test_position_mode_on_thesis_3dof(models):
    m = models["thesis_3dof"]
    p = m.fk([1.57, 0.7, 0.45])[:3, 3]
    r = solve(m, p, rng=0, timeout=BUDGET)
    assert r.success and r.mode == "position" and math.isnan(r.orientation_error)
    assert np.linalg.norm(m.fk(r.q)[:3, 3] - p) == pytest.approx(r.position_error, abs=1e-15)
    assert r.position_error <= 2e-5
    assert any(np.allclose(np.remainder(r.q - s.q + math.pi, 2 * math.pi) - math.pi, 0, atol=1e-5)
               for s in solve_analytic(m, p))               # one of the analytic branches


def test_an_oriented_target_is_a_full_pose_unless_position_only_is_asked(models, capsys):
    """On a 4-joint arm too (as `modbot ik`): an orientation it cannot take there is not reported
    solved; asked for position only, the result is solved and still says how far off it is."""
    m = models["arm_4dof"]
    T = m.fk([0.3, 0.2, -0.4, 0.5])
    flipped = T.copy()
    flipped[:3, :3] = T[:3, :3] @ np.diag([1.0, -1.0, -1.0])           # turned π about its x axis
    r = solve(m, flipped, rng=0, timeout=BUDGET)
    assert r.mode == "pose" and not r.success and "try mode='position'" in r.message
    assert_honest(m, r, flipped)
    r = solve(m, flipped, mode="position", rng=0, timeout=BUDGET)
    assert r.success and r.mode == "position"
    assert_honest(m, r, flipped, position_only=True)
    _, _, angle = our_error(m, r.q, flipped)
    assert r.orientation_error == pytest.approx(angle, abs=1e-7) and angle > 1.0
    assert f"orientation is ignored, {angle:.3g} rad off" in r.message
    r = solve(m, T, rng=0, timeout=BUDGET)                            # a reachable pose: solved as one
    assert r.success and r.mode == "pose"
    rpy = ik.matrix_rpy(flipped[:3, :3])
    cli = json.loads(run_cli(["ik", "arm_4dof"] + [str(v) for v in list(flipped[:3, 3]) + list(rpy)]
                             + ["--json", "--rng-seed", "0", "--timeout", str(BUDGET)], capsys, fails=True))
    assert cli["mode"] == "pose" and not cli["success"]                  # the CLI agrees


def test_prefer_closest_returns_the_solution_nearest_the_seed(models):
    m = models["thesis_3dof"]
    p = m.fk([0.3, -1.2, 2.0])[:3, 3]
    sols = [s.q for s in solve_analytic(m, p)]
    assert len(sols) == 4
    seed = sols[2] + np.array([0.3, -0.2, 0.25])
    r = solve(m, p, seed=seed, prefer_closest=True, timeout=0.02, rng=1)
    assert r.success and "nearest the seed" in r.message
    nearest = min(sols, key=lambda s: np.linalg.norm(s - seed))
    assert r.q == pytest.approx(nearest, abs=1e-5)


def test_narrow_joint_limits_are_respected(tmp_path):
    path = tmp_path / "narrow.yaml"
    path.write_text("name: narrow\nbase: {mount: top}\nmodules:\n"
                    + "".join(f"  - {{type: active, twist_deg: {t}}}\n" for t in (-90, 180, -90, 90, -90, 90))
                    + "joint_limits:\n"
                    + "".join(f"  joint{k}: {{lower_deg: -100, upper_deg: 100}}\n" for k in range(1, 7)))
    model = RobotModel.from_config(str(path))
    rng = np.random.default_rng(13)
    solved = 0
    for _ in range(20):
        T = model.fk(rng.uniform(model.lower, model.upper))
        r = solve(model, T, rng=rng, timeout=BUDGET)
        assert np.all(r.q >= model.lower) and np.all(r.q <= model.upper)       # also when it fails
        assert_honest(model, r, T)
        solved += r.success
    assert solved >= 15


def test_unreachable_target_fails_honestly(models):
    m = models["arm_6dof"]
    T = m.fk(np.zeros(6))
    T[:3, 3] = [2.0, 0.0, 0.4]
    r = solve(m, T, rng=0, timeout=0.01)
    assert not r.success and r.message.startswith("no solution") and r.restarts > 0
    assert_honest(m, r, T)
    assert r.position_error > 1.0


def test_weighted_mode_weighs_orientation(models):
    """weights (1, 1, 1, 1e-3, 1e-3, 1e-3): orientation to tol / 1e-3 = 1e-2 rad suffices."""
    m = models["arm_5dof"]
    rng = np.random.default_rng(14)
    T = m.fk(rng.uniform(m.lower, m.upper))
    T[:3, :3] = T[:3, :3] @ rotz(5e-3)                   # a 5-joint arm cannot follow exactly
    r = solve(m, T, mode="weighted", weights=(1, 1, 1, 1e-3, 1e-3, 1e-3), rng=rng, timeout=BUDGET)
    assert r.success and r.mode == "weighted", r.message
    dp, rot, angle = our_error(m, r.q, T)
    assert np.all(np.abs(dp) <= TOL) and np.all(np.abs(rot) <= 1e-2) and r.orientation_error == pytest.approx(angle)
    assert not solve(m, T, mode="pose", rng=rng, timeout=0.002).success


def test_weighted_mode_with_a_free_axis(models):
    """weights (1, 1, 1, 1, 1, 0): the rotation about the target's z axis is free."""
    m = models["arm_5dof"]
    rng = np.random.default_rng(16)
    T = m.fk(rng.uniform(m.lower, m.upper))
    T[:3, :3] = T[:3, :3] @ rotz(0.4)
    w = (1, 1, 1, 1, 1, 0)
    r = solve(m, T, mode="weighted", weights=w, rng=rng, timeout=0.5)     # numpy LM: slower
    assert r.success, r.message
    dp, rot, _ = our_error(m, r.q, T)
    assert np.max(np.abs(np.concatenate([dp, rot])) * np.array(w)) <= TOL
    assert r.orientation_error == pytest.approx(0.4, abs=1e-3)       # reported, honestly


def rotz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


# --- the thesis' baseline -----------------------------------------------------------------------

def test_kdl_nr_baseline(models):
    m = models["arm_6dof"]
    rng = np.random.default_rng(15)
    solved = 0
    for _ in range(20):
        T = m.fk(rng.uniform(m.lower, m.upper))
        r = ik.solve_kdl_nr(m, T, rng=rng)
        assert r.solver == "kdl_nr" and r.restarts <= 5
        assert_honest(m, r, T)
        solved += r.success
    assert solved >= 15
    with pytest.raises(ValueError, match="full poses only"):
        ik.solve_kdl_nr(m, [0.3, 0.0, 0.4])


def test_kdl_nr_jl_calibration_solver(ur5):
    T = ur5.fk([0.1, -0.5, 0.4, 0.2, 0.3, -0.1])
    r = ik.solve_kdl_nr_jl(ur5, T)
    assert_honest(ur5, r, T)


@pytest.mark.parametrize("bad", [[0.1, 0.2, float("nan")], np.full((4, 4), np.nan), [0.1, 0.2], np.eye(3),
                                 np.diag([1.0, 1.0, -1.0, 1.0]), np.diag([2.0, 1.0, 1.0, 1.0]), "pose", None])
@pytest.mark.parametrize("solver", [ik.solve, ik.solve_kdl_nr])
def test_bad_targets(models, bad, solver):
    with pytest.raises(ValueError):
        solver(models["arm_6dof"], bad)


def test_bad_arguments(models):
    m = models["arm_6dof"]
    T = m.fk(np.zeros(6))
    with pytest.raises(ValueError, match="seed has 3 values"):
        solve(m, T, seed=[0, 0, 0])
    with pytest.raises(ValueError, match=r"seed\[1\]"):
        solve(m, T, seed=[0, float("inf"), 0, 0, 0, 0])
    with pytest.raises(ValueError, match="mode"):
        solve(m, T, mode="fast")
    with pytest.raises(ValueError, match="weights"):
        solve(m, T, mode="weighted", weights=(1, 1, 1))
    with pytest.raises(ValueError, match="orientation"):
        solve(m, T[:3, 3], mode="pose")
    with pytest.raises(ValueError, match="tol"):
        solve(m, T, tol=0)


# --- the benchmark ------------------------------------------------------------------------------

def test_benchmark_core(models):
    m = models["arm_4dof"]
    r = ik.benchmark(m, n=15, seed=4, solvers=("kdl_nr", "default"))
    assert r["dof"] == 4 and r["n"] == 15 and r["mode"] == "pose"
    for name, s in r["solvers"].items():
        assert 0 <= s["success_rate"] <= 1 and s["solved"] == round(15 * s["success_rate"])
        assert s["limit_violations"] == 0 and s["false_claims"] == 0 and s["mean_time"] > 0
        assert s["AEE"] <= TOL ** 2 * 3 and s["ARE"] >= 0       # eq. 7.3: mean of squared errors
    assert r["solvers"]["default"]["success_rate"] == 1.0
    seen = []
    ik.benchmark(m, n=3, seed=4, solvers=("default",), mode="position", progress=lambda *a: seen.append(a))
    assert seen == [("default", 1, 3), ("default", 2, 3), ("default", 3, 3)]
    with pytest.raises(ValueError, match="full poses only"):
        ik.benchmark(m, n=3, mode="position")


# --- the command line ---------------------------------------------------------------------------

def run_cli(argv, capsys, fails=False):
    from modbot_bringup.commands_ik import register
    p = argparse.ArgumentParser()
    sub = p.add_subparsers()
    register(sub)
    args = p.parse_args(argv)
    if fails:
        with pytest.raises(ValueError):
            args.func(args)
    else:
        args.func(args)
    return capsys.readouterr().out


def test_cli_ik_analytic_all_branches(capsys, models):
    m = models["thesis_3dof"]
    x, y, z = m.fk([1.57, 0.7, 0.45])[:3, 3]
    out = json.loads(run_cli(["ik", "thesis_3dof", str(x), str(y), str(z), "--all", "--json"], capsys))
    assert out["method"] == "analytic" and out["success"] and len(out["solutions"]) == 2
    assert out["solutions"][0]["q"] == pytest.approx([1.57, 0.7, 0.45], abs=1e-9)
    text = run_cli(["ik", "thesis_3dof", str(x), str(y), str(z), "--all", "--deg"], capsys)
    assert "θ1+ θ3- θ2+" in text and "25.783101" in text         # 0.45 rad in degrees


def test_cli_ik_literal_eight_sets(capsys):
    out = json.loads(run_cli(["ik", "thesis_3dof", "0.0002", "0.3062", "0.3271", "--literal", "--json"], capsys))
    sets = out["literal_sets"]
    assert [s["set"] for s in sets] == list(range(1, 9)) and sets[1]["q"][1] == pytest.approx(-3.3924, abs=1e-4)
    assert [s["fk_error"] < 1e-9 for s in sets] == [True, False, True] + [False] * 5
    text = run_cli(["ik", "thesis_3dof", "0.0002", "0.3062", "0.3271", "--literal"], capsys)
    assert "IK 5  θ1- θ3+ θ2+  q = (-1.5714, 0.4623, 0.0000) rad  k = 6.3689" in text


def test_cli_ik_default_and_kdl_nr(capsys, models):
    m = models["arm_6dof"]
    q = [0.2, -0.4, 0.9, 0.3, -0.8, 0.5]
    T = m.fk(q)
    from modbot_kdl.ik import matrix_rpy
    rpy = [math.degrees(a) for a in matrix_rpy(T[:3, :3])]
    args = ["ik", "arm_6dof"] + [str(v) for v in T[:3, 3]] + [str(v) for v in rpy] + ["--deg", "--json"]
    for method in ("default", "kdl_nr"):
        out = json.loads(run_cli(args + ["--method", method, "--rng-seed", "1", "--timeout", "0.05"], capsys))
        assert out["success"] and out["mode"] == "pose" and out["unit"] == "deg"
        assert m.fk([math.radians(a) for a in out["q"]]) == pytest.approx(T, abs=5e-5)
    out = run_cli(["ik", "arm_4dof", "0.3", "0.1", "0.5", "--seed-q", "0", "10", "20", "30", "--deg"], capsys)
    assert "position target" in out and "rad" not in out.split("q =")[1].split("\n")[0]


@pytest.mark.parametrize("argv, message", [
    (["ik", "thesis_3dof", "1", "0", "0", "--all"], "no solution: out of reach"),
    (["ik", "arm_4dof", "0.3", "0", "0.4", "--method", "analytic"], "Fig. 3.1"),
    (["ik", "thesis_3dof", "0.3", "0", "0.4", "0", "0", "0", "--method", "analytic"], "position-only"),
    (["ik", "arm_6dof", "0.3", "0", "0.4", "--method", "kdl_nr"], "full poses only"),
    (["ik", "arm_6dof", "0.3", "0", "0.4", "--all", "--method", "default"], "--all"),
    (["ik", "arm_6dof", "0.3", "0", "0.4", "--literal", "--method", "kdl_nr"], "--literal"),
    (["ik", "arm_6dof", "0.3", "0"], "X Y Z"),
    (["ik", "arm_6dof", "0.3", "0", "nan"], "non-finite"),
    (["ik", "arm_6dof", "0.3", "0", "0.4", "--seed-q", "0", "0"], "--seed-q has 2 values"),
    (["ik", "arm_6dof", "5", "0", "0.4", "--timeout", "0.001"], "no solution"),
])
def test_cli_ik_errors_are_one_line(argv, message, capsys):
    with pytest.raises(ValueError) as e:
        run_cli(argv, capsys)
    assert message in str(e.value) and "\n" not in str(e.value)


def test_cli_ik_usage_is_one_target():
    """The usage line says what is accepted (3 or 6 numbers), and two targets are refused in one line."""
    usage = subprocess.run(["modbot", "ik", "-h"], capture_output=True, text=True, timeout=60).stdout
    assert "config X Y Z [R P Y]\n" in usage and "..." not in usage.split("positional")[0].split("--json]")[1]
    two = ["0.3", "0", "0.4", "0", "0", "0"] * 2
    p = subprocess.run(["modbot", "ik", "arm_6dof", *two], capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and p.stderr.strip() == ("modbot ik: give the target as X Y Z (m) or X Y Z R P Y; "
                                                      "got 12 numbers")


def test_cli_ik_bench(capsys):
    out = json.loads(run_cli(["ik-bench", "arm_4dof", "-n", "5", "--json", "--no-progress", "--cpu-time"], capsys))
    r = out["results"][0]
    assert r["n"] == 5 and set(r["solvers"]) == {"kdl_nr", "default"} and r["clock"] == "cpu"
    assert "CPU time" in out["conditions"]["timing"]
    assert out["conditions"]["tol"] == 1e-5 and out["conditions"]["timeout"] == 0.005
    text = run_cli(["ik-bench", "arm_5dof", "-n", "4", "--no-progress"], capsys)
    assert "thesis Table 7.1" in text and "SQUARED" in text and "average time (7.2)" in text


def test_bench_script_runs(tmp_path):
    env = dict(os.environ)
    p = subprocess.run([sys.executable, os.path.join(REPO, "bench", "ik_bench.py"), UR5, "-n", "4", "--json",
                        "--solvers", "default,kdl_nr"], capture_output=True, text=True, env=env, timeout=120)
    assert p.returncode == 0, p.stderr
    r = json.loads(p.stdout)["results"][0]
    assert r["ur5"] and r["dof"] == 6 and r["n"] == 4
    assert "default" in p.stderr and "100%" in p.stderr          # the progress bar
    bad = subprocess.run([sys.executable, os.path.join(REPO, "bench", "ik_bench.py"), "nope"],
                         capture_output=True, text=True, env=env, timeout=60)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1
