"""Configuration synthesis (modbot_kdl.synthesis_config): the fast module-rule kinematics against
KDL, the batched IK, the search on seeded recovery tasks, payload and collision rejections, bad
input, the written configuration, and §2.3.2 on the coupling's grid."""
import math

import numpy as np
import pytest
import yaml

from modbot_description import ConfigError, build_urdf, load_library
from modbot_description.config import parse_config
from modbot_kdl import synthesis_config as sc
from modbot_kdl.model import RobotModel
from modbot_kdl.synthesis_config import (ModuleGeometry, conditioning_batch, config_yaml, fk_batch, gravity_batch,
                                         load_task, parse_task, random_task, rr_grid_study, same_configuration,
                                         synthesize)

LIB = load_library()


def model_of(mount, twists, tool="tool0", gripper=False):
    data = {"name": "t", "base": {"mount": mount},
            "modules": [{"type": "active", "twist_deg": float(t)} for t in twists] + ([{"type": "gripper"}] if gripper else [])}
    return RobotModel.from_urdf(build_urdf(parse_config(data, "t", LIB), LIB), "base_link", tool)


def random_chains(rng, count, max_n=6):
    grid = sc.twist_grid(LIB)
    for _ in range(count):
        n = int(rng.integers(1, max_n + 1))
        yield str(rng.choice(["top", "side"])), rng.choice(grid, size=n), rng.uniform(-math.pi, math.pi, (3, n))


def kdl_check(candidate, task):
    """Independent check of a result on the KDL model: every target within tolerance, the torques
    within the stall torque."""
    model = model_of(candidate.mount, candidate.twists_deg, task.tool, task.gripper)
    loaded = model.with_payload(task.payload_mass, task.payload_com) if task.payload_mass else model
    for target, q in zip(task.targets, candidate.q):
        T = model.fk(q)
        assert np.linalg.norm(T[:3, 3] - target.position) <= task.position_tolerance
        if target.rotation is not None:
            angle = math.acos(np.clip(0.5 * (np.trace(target.rotation.T @ T[:3, :3]) - 1), -1, 1))
            assert angle <= target.orientation_tolerance + 1e-9
        assert np.max(np.abs(loaded.gravity(q))) <= 6.0 + 1e-9


# --- the fast kinematics is the module rule ------------------------------------------------------

@pytest.mark.parametrize("tool,gripper", [("tool0", False), ("tool0", True), ("tcp", True)])
def test_fast_forward_kinematics_gravity_and_conditioning_match_kdl(tool, gripper):
    geom = ModuleGeometry(LIB, tool, gripper)
    rng = np.random.default_rng(1)
    for mount, twists, Q in random_chains(rng, 12):
        model = model_of(mount, twists, tool, gripper)
        loaded = model.with_payload(0.4, (0.01, -0.02, 0.03))
        f = sc._batch(geom, geom.mount_index(mount), np.radians(twists), Q)
        T = fk_batch(geom, geom.mount_index(mount), np.radians(twists), Q)
        G = gravity_batch(geom, f, 0.4, (0.01, -0.02, 0.03))
        C = conditioning_batch(f, len(twists))
        for i, q in enumerate(Q):
            np.testing.assert_allclose(T[i], model.fk(q), atol=1e-12)
            np.testing.assert_allclose(G[i], loaded.gravity(q), atol=1e-11)
            s = model.singular_values(q)
            assert C[i] == pytest.approx(s[-1] / s[0], abs=1e-10)


def test_the_symmetries_the_search_relies_on():
    """The last twist does not move tool0 or the tcp; negating every twist and joint mirrors the
    tool position in joint 1's xz plane (which joint 1 turns onto itself)."""
    for tool, gripper in (("tool0", False), ("tcp", True)):
        geom = ModuleGeometry(LIB, tool, gripper)
        rng = np.random.default_rng(2)
        for mount, twists, Q in random_chains(rng, 10):
            m = geom.mount_index(mount)
            tw = np.radians(twists)
            other = tw.copy()
            other[-1] = rng.uniform(-math.pi, math.pi)
            np.testing.assert_allclose(fk_batch(geom, m, tw, Q)[:, :3, 3], fk_batch(geom, m, other, Q)[:, :3, 3],
                                       atol=1e-12)
            R0, p0 = geom.mount_R[m], geom.mount_p[m]
            M = R0 @ np.diag([1.0, -1.0, 1.0]) @ R0.T          # reflection in joint 1's xz plane
            mirrored = fk_batch(geom, m, -tw, -Q)[:, :3, 3]
            np.testing.assert_allclose(mirrored - p0, (fk_batch(geom, m, tw, Q)[:, :3, 3] - p0) @ M.T, atol=1e-12)


def test_batched_ik_reaches_generated_targets_and_kdl_agrees():
    geom = ModuleGeometry(LIB)
    rng = np.random.default_rng(3)
    twists = np.radians([-90.0, 180.0, -90.0, 90.0])
    model = model_of("top", np.degrees(twists))
    targets = np.array([model.fk(q)[:3, 3] for q in rng.uniform(-math.pi, math.pi, (50, 4))])
    K = len(targets)
    tw = np.tile(twists, (K, 1))
    pr = sc._Problems(np.full(K, geom.mount_index("top")), np.cos(tw).T, np.sin(tw).T, targets.T)
    q, pos, _, _ = sc.solve_batch(geom, pr, rng.uniform(-math.pi, math.pi, (4, K)))
    reached = pos < 1e-3
    assert reached.mean() > 0.7                            # one random start each; the racing restarts the rest
    assert np.median(pos[reached]) < 1e-9                  # converged, not merely within tolerance
    for i in np.flatnonzero(reached):
        assert np.linalg.norm(model.fk(q[:, i])[:3, 3] - targets[i]) == pytest.approx(pos[i], abs=1e-12)
        assert np.all(np.abs(q[:, i]) <= math.pi + 1e-12)


# --- the search ----------------------------------------------------------------------------------

@pytest.mark.parametrize("seed", [0, 1])
def test_recovery_of_position_targets(seed):
    task, _ = random_task(3, seed)
    result = synthesize(task, budget=30, top=3, seed=seed)
    assert result.solved and not result.budget_exhausted
    best = result.best
    assert best.verified and best.n <= 3 and best.last_twist_free
    kdl_check(best, task)
    assert [c.rank for c in result.candidates] == list(range(1, len(result.candidates) + 1))
    assert all(a.score >= b.score for a, b in zip(result.candidates, result.candidates[1:]))


def test_recovery_of_full_poses_finds_the_generator():
    task, gen = random_task(3, 4, orientation=True)
    result = synthesize(task, budget=30, top=2, seed=0)
    assert result.solved
    kdl_check(result.best, task)
    assert not result.best.last_twist_free
    assert any(same_configuration(c, gen, position_only=False) for c in result.candidates)


def test_exactly_five_modules_when_asked():
    task, _ = random_task(5, 7)
    result = synthesize(task, budget=40, top=2, sizes=[5])
    assert result.solved and result.sizes == [5]
    assert all(c.n == 5 for c in result.candidates)
    kdl_check(result.best, task)


def test_a_payload_that_no_assembly_holds_is_rejected_with_the_joint_and_torque():
    heavy = synthesize("payload_reach", budget=40, top=1)
    assert not heavy.solved
    message = heavy.failure()
    assert "exceeds the stall torque" in message and "N·m at joint" in message and "at target" in message
    assert heavy.sizes == [5]                        # 1-4 modules cannot reach the targets at all
    assert all(r.constraint == "reach" for r in heavy.rejections if r.n < 5)
    torque = [r for r in heavy.rejections if r.constraint == "torque"]
    assert torque and min(r.value for r in torque) > 6.0
    light = synthesize("payload_reach_light", budget=40, top=1)
    assert light.solved
    assert light.best.worst_torque <= 6.0
    kdl_check(light.best, load_task("payload_reach_light"))


def test_an_unreachable_target_is_named():
    task = parse_task({"targets": [{"name": "close_by", "position": [0.2, 0.0, 0.5]},
                                   {"name": "moon", "position": [3.0, 0.0, 0.4]}],
                       "inventory": {"active": 3}}, "t", LIB)
    result = synthesize(task, budget=10)
    assert not result.solved and result.sizes == []          # pruned by reach before any IK
    assert result.failure().startswith("target moon is 2.9")
    assert "3 modules reach 0.352 m at most" in result.failure() and "close_by" not in result.failure()
    # within the reach bound but off the one-module circle: found by the IK, named with the residual
    task = parse_task({"targets": [{"name": "on", "position": [0.112, 0.0, 0.427]},
                                   {"name": "off", "position": [0.05, 0.0, 0.45]}],
                       "inventory": {"active": 1, "mounts": ["top"]}}, "t", LIB)
    result = synthesize(task, budget=10)
    assert not result.solved
    assert "target off" in result.failure() and "mm off" in result.failure()
    assert result.missed_by_target == {"off": 1}


def test_obstacles_and_self_collision_are_checked_on_the_real_geometry():
    # a sphere around the only target: the tool's own module is inside it in every candidate
    task = parse_task({"targets": [{"name": "inside", "position": [0.25, 0.0, 0.5]}],
                       "obstacles": [{"name": "ball", "type": "sphere", "radius": 0.04,
                                      "pose": {"position": [0.25, 0.0, 0.5]}}],
                       "inventory": {"active": 3}}, "t", LIB)
    result = synthesize(task, budget=20, top=1)
    assert not result.solved and "collides" in result.failure() and "ball" in result.failure()
    # self-collision: a folded pose of three modules with parallel axes
    task = parse_task({"targets": [{"position": [0.2, 0.0, 0.5]}], "self_collision": True}, "t", LIB)
    synth = sc.Synthesizer(task)
    verifier = sc._Verifier(synth, task)
    config = parse_config({"name": "c", "modules": [{"type": "active", "twist_deg": t} for t in (90, 0, 0)]}, "c", LIB)
    scene = sc._RobotScene(verifier, build_urdf(config, LIB))
    try:
        assert scene.collision(np.zeros(3), config.joint_names) == ""
        assert "module1_housing hits module2_coupling" == scene.collision(np.array([0.0, math.pi, 0.0]),
                                                                         config.joint_names)
    finally:
        scene.close()
        verifier.close()


def test_joint_limits_of_the_task_are_kept_and_written():
    task = parse_task({"targets": [{"position": [0.25, 0.1, 0.45]}, {"position": [0.1, -0.2, 0.35]}],
                       "joint_limits_deg": [-90, 90], "inventory": {"active": 3}}, "t", LIB)
    result = synthesize(task, budget=20, top=1)
    assert result.solved
    assert np.all(np.abs(np.array(result.best.q)) <= math.pi / 2 + 1e-9)
    data = yaml.safe_load(config_yaml(result.best, task))
    assert data["joint_limits"]["joint1"] == {"lower_deg": -90.0, "upper_deg": 90.0}
    config = parse_config(data, "synth", LIB)
    assert config.joint_limits["joint1"].upper == pytest.approx(math.pi / 2)


def test_the_written_configuration_builds_and_reaches_the_targets():
    task, _ = random_task(3, 5, gripper=True)
    assert task.tool == "tcp"
    result = synthesize(task, budget=30, top=1)
    text = config_yaml(result.best, task, name="picked")
    assert text.startswith("# picked: synthesized by `modbot synthesize`")
    config = parse_config(yaml.safe_load(text), "picked.yaml", LIB)
    assert config.gripper and config.dof == result.best.n and config.mount == result.best.mount
    model = RobotModel.from_urdf(build_urdf(config, LIB), "base_link", "tcp")
    for target, q in zip(task.targets, result.best.q):
        assert np.linalg.norm(model.fk(q)[:3, 3] - target.position) <= task.position_tolerance


def test_search_arguments_are_checked():
    task, _ = random_task(2, 0)
    with pytest.raises(ValueError, match="budget"):
        synthesize(task, budget=0)
    with pytest.raises(ValueError, match="top"):
        synthesize(task, top=0)
    with pytest.raises(ValueError, match="sizes"):
        synthesize(task, sizes=[4])


# --- task files ----------------------------------------------------------------------------------

BAD_TASKS = [
    ({"targets": []}, "targets"),
    ({}, "targets: missing"),
    ({"targets": [{"position": [0.1, 0.2]}]}, "targets[0].position"),
    ({"targets": [{"position": [0.1, 0.2, 0.3], "rpy_deg": [0, 0, 0], "rpy": [0, 0, 0]}]}, "targets[0].rpy"),
    ({"targets": [{"position": [0.1, 0.2, 0.3], "orientation_tolerance_deg": 5}]}, "targets[0].orientation_tolerance"),
    ({"targets": [{"position": [0.1, 0.2, 0.3], "speed": 1}]}, "targets[0].speed: unknown key"),
    ({"targets": [{"position": [0.1, 0.2, 0.3]}], "inventory": {"active": 0}}, "inventory.active"),
    ({"targets": [{"position": [0.1, 0.2, 0.3]}], "inventory": {"mounts": ["roof"]}}, "inventory.mounts"),
    ({"targets": [{"position": [0.1, 0.2, 0.3]}], "payload": {"mass": -1}}, "payload.mass"),
    ({"targets": [{"position": [0.1, 0.2, 0.3]}], "obstacles": [{"type": "cone"}]}, "obstacles[0].type"),
    ({"targets": [{"position": [0.1, 0.2, 0.3]}], "obstacles": [{"type": "box", "size": [1, 1, 1]}]},
     "obstacles[0].pose.position: missing"),
    ({"targets": [{"position": [0.1, 0.2, 0.3]}], "obstacles": [{"type": "cylinder", "radius": 0.1,
                                                                  "pose": {"position": [0, 0, 0]}}]},
     "obstacles[0].height: missing"),
    ({"targets": [{"position": [0.1, 0.2, 0.3]}], "tool": "tcp"}, "tool: tcp is the gripper's frame"),
    ({"targets": [{"position": [0.1, 0.2, 0.3]}], "joint_limits_deg": [90, -90]}, "joint_limits_deg"),
    ({"targets": [{"position": [0.1, 0.2, 0.3]}], "objective": {"speed": 1}}, "objective.speed"),
    ({"targets": [{"position": [0.1, 0.2, 0.3]}], "budget": 3}, "budget: unknown key"),
    ([1, 2], "must be a YAML mapping"),
]


@pytest.mark.parametrize("data,key", BAD_TASKS)
def test_malformed_tasks_name_the_key(tmp_path, data, key):
    path = tmp_path / "task.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError) as e:
        load_task(str(path))
    assert key in str(e.value) and str(path) in str(e.value)


def test_task_files_that_are_not_yaml_or_missing(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("targets: [\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_task(str(path))
    with pytest.raises(ConfigError, match="no such task file"):
        load_task(str(tmp_path / "none.yaml"))


def test_shipped_tasks_load():
    for name in ("payload_reach", "payload_reach_light", "shelf_pick", "recovery_4"):
        task = load_task(name)
        assert task.targets and task.inventory >= 1
    shelf = load_task("shelf_pick")
    assert shelf.tool == "tcp" and shelf.self_collision and len(shelf.obstacles) == 2
    pick = shelf.targets[0]
    np.testing.assert_allclose(pick.rotation[:, 2], [0, 0, -1], atol=1e-12)        # approach straight down
    assert pick.orientation_tolerance == pytest.approx(math.radians(10))


def test_orientations_as_rpy_or_quaternion_agree():
    a = parse_task({"targets": [{"position": [0.1, 0.2, 0.3], "rpy_deg": [0, 90, 0]}]}, "t", LIB).targets[0]
    h = math.sqrt(0.5)
    b = parse_task({"targets": [{"position": [0.1, 0.2, 0.3], "quaternion": [0, h, 0, h]}]}, "t", LIB).targets[0]
    np.testing.assert_allclose(a.rotation, b.rotation, atol=1e-12)
    # the obstacles' poses go to pybullet as quaternions: the conversion back is exact at every angle
    rng = np.random.default_rng(0)
    rotations = [np.diag([1.0, -1.0, -1.0]), np.array([[0.0, -1, 0], [-1, 0, 0], [0, 0, -1]])]    # 180° turns
    rotations += [sc.pose_matrix(rpy=rng.uniform(-math.pi, math.pi, 3))[:3, :3] for _ in range(20)]
    for R in rotations:
        q = sc._quaternion(R)
        back = parse_task({"targets": [{"position": [0, 0, 0.5], "quaternion": q}]}, "t", LIB).targets[0].rotation
        np.testing.assert_allclose(back, R, atol=1e-12)


# --- §2.3.2 on the grid ----------------------------------------------------------------------------

def test_rr_case_study_on_the_coupling_grid():
    study = rr_grid_study()
    best = study["best"]
    assert best["alpha1_deg"] == pytest.approx(90.0)              # the on-grid neighbour of 1.79 rad (102.6°)
    rows = {round(r["alpha1_deg"]): r for r in study["rows"]}
    assert rows[90]["rms_thesis_d"] < rows[120]["rms_thesis_d"] < rows[150]["rms_thesis_d"]
    assert rows[270]["rms_thesis_d"] == pytest.approx(rows[90]["rms_thesis_d"], rel=1e-9)   # the mirror twist
    free = study["thesis"]["rms_on_these_points"]
    assert free <= best["rms_thesis_d"] and best["rms_best_d"] <= best["rms_thesis_d"]
    exact = rr_grid_study(noise=0.0)
    assert exact["thesis"]["rms_on_these_points"] < 1e-9 < exact["best"]["rms_thesis_d"] < 0.01
