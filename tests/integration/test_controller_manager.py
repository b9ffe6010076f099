"""The controller manager on SimHW with a live rosmaster: real actionlib goals, switches, services."""
import json
import math
import os
import subprocess
import sys
import time

import pytest

from graph_tools import REPO, stop

CONTROLLERS = os.path.join(REPO, "src", "modbot_control", "config", "thesis_3dof_controllers.yaml")
CLIENT = os.path.join(os.path.dirname(__file__), "jtc_client.py")


@pytest.fixture
def sim(ros_master, tmp_path):
    """controller_manager (sim, thesis_3dof) + spawner for joint_state_controller, arm_controller."""
    env = dict(ros_master)
    subprocess.run(["rosparam", "set", "/use_sim_time", "true"], env=env, check=True)
    log = open(tmp_path / "cm.log", "w")
    cm = subprocess.Popen(["rosrun", "modbot_control", "controller_manager", "_hardware:=sim",
                           "_config:=thesis_3dof", f"_controllers:={CONTROLLERS}"], env=env, stdout=log, stderr=log)
    spawner = subprocess.Popen(["rosrun", "modbot_control", "spawner", "joint_state_controller", "arm_controller",
                                "--no-unload", "--timeout", "300"], env=env, stdout=log, stderr=log)
    try:
        yield env, tmp_path / "cm.log"
    finally:
        stop(spawner)
        stop(cm)
        log.close()


def client_with_computed_torque_loaded(env, scenario):
    """The client's scenario while a spawner holds computed_torque_controller loaded (stopped)."""
    loader = subprocess.Popen(["rosrun", "modbot_control", "spawner", "--stopped", "--no-unload", "--timeout", "300",
                               "computed_torque_controller"], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        return client(env, scenario)
    finally:
        stop(loader)


def client(env, scenario, timeout=90):
    r = subprocess.run([sys.executable, CLIENT, scenario], env=env, capture_output=True, text=True, timeout=timeout)
    assert r.returncode == 0, r.stdout + r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


SUCCEEDED, PREEMPTED, ABORTED, REJECTED = 3, 2, 4, 5


def test_goal_reaches_its_target(sim):
    env, _ = sim
    out = client(env, "goal")
    assert out["state"] == SUCCEEDED and out["error_code"] == 0
    assert out["final"] == pytest.approx(out["target"], abs=math.radians(2.0))   # factory P-only servo sag


def test_second_goal_preempts_the_first(sim):
    env, _ = sim
    out = client(env, "preempt")
    assert out["first"]["state"] == PREEMPTED
    assert out["second"]["state"] == SUCCEEDED
    assert out["final"] == pytest.approx([-0.2, 0.1, 0.2], abs=math.radians(2.0))


def test_cancel_holds_the_arm(sim):
    env, _ = sim
    out = client(env, "cancel")
    assert out["state"] == PREEMPTED
    assert out["later"] == pytest.approx(out["held"], abs=math.radians(0.2))


def test_invalid_goals_get_their_codes(sim):
    env, _ = sim
    out = client(env, "invalid")
    assert out["unknown_joint"]["state"] == REJECTED and out["unknown_joint"]["error_code"] == -2
    for key in ("size", "times", "limits"):
        assert out[key]["state"] == REJECTED and out[key]["error_code"] == -1, key
    assert out["old"]["state"] == REJECTED and out["old"]["error_code"] == -3
    assert "joint1 position 7.0000 rad is beyond its limits" in out["limits"]["error_string"]


def test_switch_to_computed_torque_mid_motion_does_not_jump(sim):
    env, log = sim
    out = client_with_computed_torque_loaded(env, "switch")
    assert out["ok"], log.read_text()
    jump = max(abs(a - b) for q in out["after"] for a, b in zip(q, out["before"]))
    assert math.degrees(jump) <= 0.5


def test_list_controllers_shows_claimed_resources(sim):
    env, _ = sim
    deadline = time.time() + 60
    while True:
        out = client(env, "list")
        if out.get("arm_controller", {}).get("state") == "running" or time.time() > deadline:
            break
        time.sleep(0.5)
    assert out["arm_controller"]["claimed"] == {"hardware_interface::PositionJointInterface": ["joint1", "joint2", "joint3"]}
    assert out["joint_state_controller"]["claimed"] == {}
    assert out["query_state"]["name"] == ["joint1", "joint2", "joint3"]
    assert out["query_state"]["position"] == pytest.approx([0.0, 0.0, 0.0], abs=math.radians(2.0))  # holding (sagged) start
    assert out["state_topic"]["joint_names"] == ["joint1", "joint2", "joint3"]
    assert float(out["statistics"]["achieved_rate"]) > 0.0 and int(out["statistics"]["cycles"]) > 0   # the pace is bench/'s
    r = subprocess.run(["modbot", "cm", "status", "--json"], env=env, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    status = json.loads(r.stdout)
    assert {c["name"]: c["state"] for c in status["controllers"]}["arm_controller"] == "running"
    assert "cycle_p99" in status["loop"]


def test_upstream_discovery_finds_the_manager_and_the_trajectory_controllers(sim):
    """controller_manager_msgs.utils as rqt_controller_manager and rqt_joint_trajectory_controller use it."""
    env, log = sim
    out = client_with_computed_torque_loaded(env, "discover")
    assert out["jtc_types"] == ["arm_controller", "computed_torque_controller"]
    assert out["running_jtc"] == ["arm_controller"]
    assert out["switched"], log.read_text()
    assert out["running_jtc_after_switch"] == ["computed_torque_controller"]
    assert out["missing"] == [] and out["is_cm"]
    assert out["managers"] == ["/controller_manager"] and out["lister"] == ["/controller_manager"]


def test_clock_is_published_every_10_ms_of_sim_time_in_lockstep(sim):
    """/clock at the controller manager's ~clock_rate (100 Hz), on the multiples of 10 ms: a client's
    sim-time sleep ends on a tick at or after its deadline, and the in-loop joint states keep their
    20 ms grid (lockstep: the stamps are the loop's simulated time, not the clock's)."""
    env, _ = sim
    out = client(env, "clock")
    ticks = out["ticks"]
    assert len(ticks) > 20 and all(b > a for a, b in zip(ticks, ticks[1:]))
    assert all(abs(t * 100 - round(t * 100)) < 1e-6 for t in ticks)
    for asked, slept in out["sleeps"]:
        assert slept >= asked - 1e-9 and abs(slept * 100 - round(slept * 100)) < 1e-6, (asked, slept)
    gaps = [b - a for a, b in zip(out["stamps"], out["stamps"][1:])]
    assert gaps and all(g > 0 and abs(g / 0.02 - round(g / 0.02)) < 1e-6 for g in gaps)

