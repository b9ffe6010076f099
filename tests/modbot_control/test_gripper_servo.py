"""The simulated gripper's firmware in the control loop (GripperServoController, issue 18): a WRITE
is taken at the next 20 ms frame of the loop's time, so the same command gives the same closing,
stop and hold whenever in the frame it arrived; the firmware rules themselves are SimServo's
(tests/integration/test_gripper_sim.py)."""
import math

import pytest

from modbot_control.controller import controller_class
from modbot_control.controllers.gripper_servo import GripperServoController
from modbot_control.errors import ControlError
from modbot_control.robot_hw import JointHandle, JointLimits, RobotHW

DT = 0.001
CONTACT_DEG, STIFFNESS = 40.0, 0.05      # blocked fingers: N·m of load per degree past the contact


class FingersHW(RobotHW):
    """gripper_servo as an ideal position servo whose fingers meet an object at CONTACT_DEG: the
    angle stops there and the load grows with the set-point's lead past it."""

    def __init__(self):
        super().__init__([JointHandle("gripper_servo", ("position",), JointLimits(0.0, math.pi, math.inf, 1.3))])

    def _read(self, time, period):
        pass

    def _write(self, time, period):
        j = self.joints["gripper_servo"]
        setpoint = math.degrees(j.command.get("position", j.position))
        j.position = math.radians(min(setpoint, CONTACT_DEG))
        j.effort = STIFFNESS * max(0.0, setpoint - CONTACT_DEG)


def run(arrival, until=1.5):
    """Close with a 0.25 N·m threshold, the command arriving at ``arrival`` s: the published states."""
    hw = FingersHW()
    c = GripperServoController("gripper_controller", hw, {"joints": ["gripper_servo"]})
    states = []
    c.publisher = states.append
    hw.do_switch(c.claims, {})
    c.starting(0.0)
    t, sent = 0.0, False
    while t < until:
        if not sent and t >= arrival - 1e-9:
            c.command(math.pi, 0.25, seq=1)
            sent = True
        hw.read(t, DT)
        c.update(t, DT)
        hw.write(t, DT)
        t = round(t + DT, 9)
    return states


def test_the_type_is_registered_with_a_ros_adapter():
    assert controller_class("modbot_control/GripperServoController") is GripperServoController
    assert GripperServoController.ros_adapter.startswith("modbot_control.controllers.gripper_servo_ros:")


def test_a_command_is_taken_at_the_next_frame_and_acknowledged_there():
    states = run(0.205)
    taken = next(s for s in states if s.command_seq == 1)
    assert taken.stamp == pytest.approx(0.22) and taken.target == pytest.approx(180.0)
    assert [round(s.stamp, 6) for s in states[:3]] == [0.0, 0.02, 0.04]         # one state per frame


def test_the_grasp_is_the_same_whenever_in_the_frame_the_command_came():
    runs = [run(a) for a in (0.201, 0.213, 0.219)]
    assert runs[0] == runs[1] == runs[2]
    stalled = [s for s in runs[0] if s.stalled]
    assert stalled and stalled[0].load <= 0.25                # the firmware's stop and hold happened


def test_a_frame_later_it_is_the_same_grasp_a_frame_later():
    def after_command(states):
        t0 = next(s.stamp for s in states if s.command_seq)
        return [(s.stamp - t0, s.setpoint, s.load, s.stalled) for s in states if s.command_seq and s.stamp - t0 < 1.0]

    early, late = after_command(run(0.201)), after_command(run(0.221))
    assert [s[3] for s in early] == [s[3] for s in late] and any(s[3] for s in early)
    flat = lambda states: [x for s in states for x in s[:3]]
    assert flat(early) == pytest.approx(flat(late), abs=1e-9)      # up to the float sums of times


@pytest.mark.parametrize("params, message", [
    ({"joints": ["gripper_servo"], "slew_rate": 0}, "slew_rate' must be a positive number"),
    ({"joints": ["gripper_servo"], "stall_samples": 0}, "stall_samples' must be an integer >= 1"),
    ({"joints": ["gripper_servo"], "sample_rate": "fast"}, "sample_rate' must be a positive number"),
])
def test_bad_parameters_are_refused_naming_them(params, message):
    with pytest.raises(ControlError, match=message):
        GripperServoController("g", FingersHW(), params)


@pytest.mark.parametrize("position, threshold, message", [
    (4.0, 0.25, "outside"), (float("nan"), 0.25, "outside"), (1.0, -1.0, "must be positive")])
def test_a_bad_command_is_refused_with_the_reason(position, threshold, message):
    c = GripperServoController("g", FingersHW(), {"joints": ["gripper_servo"]})
    with pytest.raises(ControlError, match=message):
        c.command(position, threshold)
