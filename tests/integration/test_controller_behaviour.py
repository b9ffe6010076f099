"""The arm controllers as a ros_controllers user drives them (issue 14), on one live graph:
controller_manager on SimHW (thesis_3dof, /use_sim_time) with the shipped controllers (partial
goals allowed on arm_controller), started by the spawner; goals by actionlib, `rostopic pub` on
``~command``, services by `rosservice call`. The client is controller_behaviour_client.py."""
import json
import math
import os
import subprocess
import sys
import time

import pytest
import yaml

from graph_tools import REPO, stop

CONTROLLERS = os.path.join(REPO, "src", "modbot_control", "config", "thesis_3dof_controllers.yaml")
CLIENT = os.path.join(os.path.dirname(__file__), "controller_behaviour_client.py")
SUCCEEDED, PREEMPTED = 3, 2
SAG = math.radians(2.0)          # arm_controller: the MX-64's factory P-only position loop (config comment)


PROBE = '''"""A controller type for the reload test; the test edits its claims."""
from modbot_control.controller import Controller


class Probe(Controller):
    def __init__(self, name, hw, params, context=None):
        super().__init__(name, hw, params, context)
        self.claims = {}
'''


def rosservice(env, *args, quiet=False):
    """`rosservice call` (its YAML answer); with ``quiet``, None when the call fails."""
    r = subprocess.run(["rosservice", "call", *args], env=env, capture_output=True, text=True, timeout=60)
    if quiet and r.returncode != 0:
        return None
    assert r.returncode == 0, r.stdout + r.stderr
    return yaml.safe_load(r.stdout)


def names(env, quiet=False):
    """{name: state} of the loaded controllers (None with ``quiet`` while there is no manager)."""
    listing = rosservice(env, "/controller_manager/list_controllers", quiet=quiet)
    return None if listing is None else {c["name"]: c["state"] for c in listing["controller"] or []}


def wait_until(predicate, timeout=60.0):
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.3)


@pytest.fixture(scope="module")
def graph(tmp_path_factory, module_ros_master):
    tmp = tmp_path_factory.mktemp("behaviour")
    env = dict(module_ros_master, PYTHONPATH=f"{tmp}{os.pathsep}{os.environ.get('PYTHONPATH', '')}",
               PYTHONDONTWRITEBYTECODE="1")
    config = yaml.safe_load(open(CONTROLLERS))
    config["arm_controller"]["allow_partial_joints_goal"] = True
    config["probe"] = {"type": "reload_probe:Probe"}
    (tmp / "controllers.yaml").write_text(yaml.safe_dump(config))
    (tmp / "reload_probe.py").write_text(PROBE)
    subprocess.run(["rosparam", "set", "/use_sim_time", "true"], env=env, check=True)
    log = open(tmp / "cm.log", "w")
    procs = [subprocess.Popen(["rosrun", "modbot_control", "controller_manager", "_hardware:=sim",
                               "_config:=thesis_3dof", f"_controllers:={tmp / 'controllers.yaml'}",
                               "_controller_packages:=[reload_probe]"],
                              env=env, stdout=log, stderr=log)]
    for args in (["joint_state_controller", "arm_controller"],
                 ["--stopped", "arm_velocity_controller", "computed_torque_controller"]):
        # --timeout: the controller manager may take a minute to come up on a loaded machine (a hang detector)
        procs.append(subprocess.Popen(["rosrun", "modbot_control", "spawner", "--no-unload", "--timeout", "300"] + args,
                                      env=env, stdout=log, stderr=log))
    try:
        ready = {"joint_state_controller": "running", "arm_controller": "running",
                 "arm_velocity_controller": "initialized", "computed_torque_controller": "initialized"}
        wait_until(lambda: names(env, quiet=True) == ready, timeout=120)
        yield env, tmp
    finally:
        for p in reversed(procs):
            stop(p)
        log.close()


def client(env, *args, timeout=120):
    r = subprocess.run([sys.executable, CLIENT, *args], env=env, capture_output=True, text=True, timeout=timeout)
    assert r.returncode == 0, r.stdout + r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_every_action_server_publishes_its_status_at_5_hz_of_simulated_time_running_or_stopped(graph):
    env, _ = graph
    servers = {c: s for c, s in names(env).items() if c != "joint_state_controller"}
    assert set(servers.values()) == {"running", "initialized"}
    for controller, state in servers.items():
        r = subprocess.run(["rostopic", "echo", "-n", "6", f"/{controller}/follow_joint_trajectory/status/header/stamp"],
                           env=env, capture_output=True, text=True, timeout=60)
        assert r.returncode == 0, r.stdout + r.stderr
        stamps = [d["secs"] + 1e-9 * d["nsecs"] for d in yaml.safe_load_all(r.stdout) if d]
        gaps = sorted(b - a for a, b in zip(stamps, stamps[1:]))
        assert len(gaps) == 5 and gaps[2] == pytest.approx(0.2, abs=0.03), (controller, state, stamps)


@pytest.mark.parametrize("controller, points", [("arm_velocity_controller", 2), ("computed_torque_controller", 2),
                                                ("computed_torque_controller", 1), ("arm_controller", 2)])
def test_a_positions_only_goal_ends_at_rest_on_the_goal(graph, controller, points):
    env, _ = graph
    out = client(env, "hold", controller, str(points))
    assert out["state"] == SUCCEEDED and out["error_code"] == 0, out
    tolerance = SAG if controller == "arm_controller" else 0.002
    assert out["final"] == pytest.approx(out["target"], abs=tolerance)          # 1 s after SUCCEEDED
    assert out["desired_velocity"] == [0.0, 0.0, 0.0]
    assert out["desired_position"] == pytest.approx(out["target"], abs=1e-12)
    assert out["actual_accelerations"] == [] and out["error_accelerations"] == []   # not measured


def test_an_empty_trajectory_on_command_or_as_a_goal_stops_the_arm(graph):
    env, _ = graph
    out = client(env, "stop")
    for how in ("command", "goal"):
        o = out[how]
        assert o["state"] == PREEMPTED, (how, o)
        assert o["later"] == pytest.approx(o["held"], abs=math.radians(0.2)), how        # it stays stopped
        assert max(abs(a - b) for a, b in zip(o["held"], o["far"])) > 0.2, how          # well short of the goal
    assert out["goal"]["stopper"]["state"] == SUCCEEDED


def test_joints_a_partial_goal_leaves_out_keep_their_trajectory(graph):
    env, _ = graph
    out = client(env, "partial")
    assert out["first"]["state"] == PREEMPTED and out["second"]["state"] == SUCCEEDED
    assert out["final"] == pytest.approx(out["expected"], abs=SAG)
    assert abs(out["mid"][2] - out["expected"][2]) > 0.05          # joint3 was still on its way at the second end


def test_past_points_are_dropped_and_a_foreign_tolerance_ignored(graph):
    env, tmp = graph
    out = client(env, "lenient")
    assert out["state"] == SUCCEEDED, out
    assert out["final"] == pytest.approx(out["target"], abs=SAG)
    log = (tmp / "cm.log").read_text()
    assert "ignored the goal tolerance for 'jointX'" in log and "dropped 1 of 3 point(s)" in log


def test_a_controller_stopped_mid_goal_preempts_it(graph):
    env, _ = graph
    out = client(env, "stopped")
    assert out["switched"] and out["state"] == PREEMPTED and out["error_string"] == "controller stopped"


def test_a_stopped_spawner_stops_and_unloads_so_it_can_run_again(graph):
    env, _ = graph
    runs = client(env, "spawner")["runs"]                # SIGTERM, then the same spawner again and Ctrl-C
    for run in runs:
        assert run["started"] == "running" and run["exit"] == 0 and run["after"] is None, run


def test_reload_controller_libraries_is_refused_while_loaded_and_force_kill_unloads(graph):
    env, tmp = graph                                  # (last: it unloads every controller)
    out = client(env, "reload", str(tmp / "reload_probe.py"))
    assert out["load"] and out["claims_before"] == [] and out["unload"]
    assert out["refused"] and out["still"]["arm_controller"] == "running"       # refused: nothing changed
    assert out["forced"] and out["after"] == {}
    assert out["reload_probe"] and out["claims_after"] == [["gripper_servo"]]    # the code edited on disk
    assert out["reload_arm"]                                                     # modbot's own, reloaded
