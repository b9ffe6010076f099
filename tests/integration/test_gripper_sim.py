"""The gripper server in simulation (issue 6): pick up a box and carry it 20 cm without dropping it.

The graph a user starts: controller_manager on SimHW (thesis_3dof, /use_sim_time), the spawner
for joint_state_controller, arm_controller and gripper_controller, and ``gripper_server
_driver:=sim``. The client (``gripper_sim_client.py``, a subprocess) spawns a box on a pedestal
with /sim/spawn, grips it through /gripper/gripper_action and carries it with
/arm_controller/follow_joint_trajectory. The box is held by friction alone: when the fingers open,
it falls. The firmware rules of gripper_controller (`SimServo`) are also checked on their own, without a master.
"""
import doctest
import json
import os
import subprocess
import sys

import pytest

from graph_tools import REPO, stop
from modbot_control.controllers import gripper_servo
from modbot_description.fourbar import FINGER_JOINTS
from modbot_control.controllers.gripper_servo import SimServo

CONTROLLERS = os.path.join(REPO, "src", "modbot_control", "config", "thesis_3dof_controllers.yaml")
CLIENT = os.path.join(os.path.dirname(__file__), "gripper_sim_client.py")
SUCCEEDED, ABORTED = 3, 4
BOX_WIDTH = 0.024


@pytest.fixture
def sim(ros_master, tmp_path):
    env = dict(ros_master)
    subprocess.run(["rosparam", "set", "/use_sim_time", "true"], env=env, check=True)
    log_path = tmp_path / "sim.log"
    log = open(log_path, "w")
    procs = []
    try:
        for cmd in (["rosrun", "modbot_control", "controller_manager", "_hardware:=sim", "_config:=thesis_3dof",
                     f"_controllers:={CONTROLLERS}"],
                    ["rosrun", "modbot_control", "spawner", "joint_state_controller", "arm_controller",
                     "gripper_controller", "--no-unload", "--timeout", "300"],
                    ["rosrun", "modbot_gripper", "gripper_server", "_driver:=sim", "_retry:=true"]):
            procs.append(subprocess.Popen(cmd, env=env, stdout=log, stderr=log))
        yield env, log_path
    finally:
        for p in reversed(procs):
            stop(p)
        log.close()


def test_a_box_is_picked_up_and_carried_20_cm_without_dropping_it(sim):
    env, log_path = sim
    r = subprocess.run([sys.executable, CLIENT], env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr + log_path.read_text()
    out = json.loads(r.stdout.strip().splitlines()[-1])
    # the simulated driver judges grips as the firmware does
    assert out["empty_close"]["state"] == ABORTED and out["empty_close"]["text"].startswith("nothing gripped")
    assert out["open"]["state"] == SUCCEEDED, out["open"]["text"]
    assert out["undisturbed"] < 1e-3                       # the approach did not touch the box
    assert out["sag_errors"][-1] < 1e-3
    efforts = {float(k): v for k, v in out["efforts"].items()}
    for max_effort, result in efforts.items():            # max_effort bounds the grip force
        assert result["state"] == SUCCEEDED and result["stalled"], result["text"]
        assert 0.3 * max_effort < result["effort"] <= max_effort, (max_effort, result)   # ~0.5 F at 24 mm
    assert efforts[40.0]["effort"] > 1.5 * efforts[20.0]["effort"]
    grip = out["grip"]
    assert grip["state"] == SUCCEEDED and grip["stalled"], grip["text"]
    assert grip["text"].startswith("gripped at") and "N m threshold" in grip["text"] and grip["text"].isascii()
    assert BOX_WIDTH - 0.004 < grip["position"] < BOX_WIDTH + 0.002 and grip["effort"] > 10.0, grip
    # carried: lifted off the pedestal, 20 cm and more, and it stayed between the fingers throughout
    assert out["lift"] > 0.03
    assert out["carried"] >= 0.20, out
    assert out["samples"] >= 30
    assert out["max_deviation"] < 0.005 and out["hold_deviation"] < 0.005, out
    # held by friction only: open the fingers and it falls to the ground
    assert out["release"]["state"] == SUCCEEDED, out["release"]["text"]
    assert out["dropped_z"] < 0.03
    # one /joint_states stream: every message has all the joints, arm and fingers, in one order
    (order,) = out["joint_state_orders"]
    fingers = {FINGER_JOINTS[side][k] for side in FINGER_JOINTS for k in ("l2", "l3", "l4")}
    assert {"joint1", "joint2", "joint3"} | fingers <= set(order) and len(set(order)) == len(order), order


# the simulated gripper's firmware rules, without a master
def test_the_sim_firmware_docstring_examples_hold():
    assert doctest.testmod(gripper_servo).failed == 0


def closing_servo():
    servo = SimServo(angle_deg=0.0, threshold=0.25, now=0.0)
    servo.command(180.0, None, now=0.0)
    return servo


def test_a_single_load_spike_does_not_stop_the_fingers_but_two_samples_do():
    servo = closing_servo()
    assert not servo.sample(0.4, 5.0, 0.02)                # the start-up spike
    assert not servo.sample(0.01, 11.0, 0.04)
    assert not servo.sample(0.4, 17.0, 0.06) and servo.sample(0.4, 17.0, 0.08)
    assert servo.setpoint == pytest.approx(24.0) and not servo.stalled    # past the 17 deg contact; the hold
    assert not servo.sample(0.2, 17.0, 0.10)                              # at the threshold: settled
    assert servo.stalled and servo.target == servo.setpoint == pytest.approx(24.0)
    assert not servo.at_target


@pytest.mark.parametrize("threshold", [0.12, 0.2, 0.3])
def test_the_hold_bounds_the_load_by_the_threshold(threshold):
    """Blocked fingers as a spring (0.1 N·m per degree past a 17 deg contact): after the stop the
    hold brings the load to the threshold and keeps it within the firmware's band below it."""
    servo = SimServo(angle_deg=0.0, threshold=threshold, now=0.0)
    servo.command(180.0, None, now=0.0)
    t, loads = 0.0, []
    for _ in range(150):                                  # 3 s of joint states at 50 Hz
        t += 0.02
        servo.advance(t)
        load = 0.1 * max(0.0, servo.setpoint - 17.0)      # the servo pushes with the set-point's lead
        servo.sample(load, min(servo.setpoint, 17.0), t)
        loads.append(load)
    assert servo.stalled
    held = loads[-50:]                                    # the last second
    assert max(held) <= threshold + 1e-9 and min(held) >= threshold - 0.065 - 0.01


def test_opening_a_held_grip_is_exempt_while_the_object_loads_the_fingers():
    servo = closing_servo()
    servo.sample(0.4, 17.0, 0.06), servo.sample(0.4, 17.0, 0.08)
    servo.sample(0.1, 17.0, 0.5)                           # the held box swings: the load dips
    servo.sample(0.4, 17.0, 0.52)
    servo.command(0.0, None, now=0.54)
    assert not servo.sample(0.4, 17.0, 0.56) and not servo.sample(0.4, 17.0, 0.58)
    assert not servo.stalled
    servo.sample(0.01, 10.0, 0.6)                          # the fingers left the box
    servo.advance(1.0)
    assert not servo.at_target                             # the set-point is there, the fingers are not
    servo.sample(0.01, 0.4, 1.0)
    assert servo.at_target


def test_without_a_simulation_the_sim_server_exits_2_with_one_line(ros_master):
    r = subprocess.run(["rosrun", "modbot_gripper", "gripper_server", "_driver:=sim", "_boot_timeout:=0.5"],
                       env=ros_master, capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    lines = [line for line in r.stderr.splitlines() if line.startswith("gripper_server:")]
    assert lines == ["gripper_server: cannot open the simulated gripper: no /gripper_controller/state within "
                     "0.5 s: is the controller manager running with _hardware:=sim, and gripper_controller "
                     "started (rosrun modbot_control spawner gripper_controller)? (is the simulation up? "
                     "_retry:=true waits for it)"]
