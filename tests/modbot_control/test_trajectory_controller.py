"""The joint trajectory controller's core and the controller manager, on a small test plant."""
import math

import numpy as np
import pytest

from modbot_control.controllers.trajectory import (GOAL_TOLERANCE_VIOLATED, INVALID_GOAL, INVALID_JOINTS,
                                                   OLD_HEADER_TIMESTAMP, PATH_TOLERANCE_VIOLATED, GoalRejected,
                                                   TrajectoryGoal, TrajectoryPoint)
from modbot_control.errors import ControlError
from modbot_control.manager import BEST_EFFORT, STRICT, ControllerManager

from plant import Plant

DT = 0.001
PARAMS = {
    "jtc": {"type": "position_controllers/JointTrajectoryController", "joints": ["joint1", "joint2"]},
    "vjtc": {"type": "velocity_controllers/JointTrajectoryController", "joints": ["joint1", "joint2"],
             "gains": {"joint1": {"p": 20.0}, "joint2": {"p": 20.0}}},
    "ejtc": {"type": "effort_controllers/JointTrajectoryController", "joints": ["joint1", "joint2"],
             "gains": {"joint1": {"p": 200.0, "d": 5.0}, "joint2": {"p": 200.0, "d": 5.0}},
             "constraints": {"joint1": {"trajectory": 0.05}}},
    "j1": {"type": "position_controllers/JointTrajectoryController", "joints": ["joint1"]},
}


class Run:
    def __init__(self, name="jtc", plant=None):
        self.hw = plant or Plant()
        self.cm = ControllerManager(self.hw, PARAMS.get, period=DT)
        self.t = 0.0
        self.cm.cycle(self.t, DT)
        self.jtc = self.cm.load(name)
        self.cm.switch([name], [])
        self.step()

    def step(self, seconds=DT):
        for _ in range(max(1, round(seconds / DT))):
            self.t += DT
            self.cm.cycle(self.t, DT)

    def q(self):
        return np.array([self.hw.joints[j].position for j in ("joint1", "joint2")])


def goal(*points, joints=("joint1", "joint2"), **kw):
    return TrajectoryGoal(list(joints), [TrajectoryPoint(*p) for p in points], **kw)


def test_reaches_the_goal_and_succeeds():
    r = Run()
    g = r.jtc.submit(goal((1.0, [0.5, -0.4])), r.t)
    r.step(0.5)
    assert g.status == "active" and 0 < r.q()[0] < 0.5
    r.step(0.6)
    assert g.status == "succeeded" and g.error_code == 0
    assert r.q() == pytest.approx([0.5, -0.4], abs=1e-9)


def test_cubic_and_quintic_segments_pass_their_waypoints():
    r = Run()
    r.jtc.submit(goal((0.5, [0.2, 0.1], [0.4, 0.0]), (1.0, [0.4, 0.3], [0.0, 0.0], [0.0, 0.0])), r.t)
    t0 = r.t
    r.step(0.5)
    assert r.jtc.query_state(t0 + 0.5).position == pytest.approx([0.2, 0.1], abs=1e-9)
    assert r.jtc.query_state(t0 + 0.5).velocity == pytest.approx([0.4, 0.0], abs=1e-9)
    r.step(0.6)
    assert r.q() == pytest.approx([0.4, 0.3], abs=1e-9)


def test_starting_never_jumps():
    plant = Plant()
    plant.joints["joint1"].position = 1.2
    r = Run(plant=plant)
    assert r.q() == pytest.approx([1.2, 0.0])


@pytest.mark.parametrize("bad, code, message", [
    (goal((1.0, [0.1, 0.2]), joints=("joint1", "jointX")), INVALID_JOINTS, "do not match"),
    (goal((1.0, [0.1])), INVALID_GOAL, "1 positions for 2 joints"),
    (goal((1.0, [0.1, 0.2]), (1.0, [0.2, 0.2])), INVALID_GOAL, "point 1: time_from_start"),
    (goal((1.0, [0.1, math.nan])), INVALID_GOAL, "joint2 position is nan"),
    (goal((1.0, [4.0, 0.2])), INVALID_GOAL, "joint1 position 4.0000 rad is beyond its limits"),
    (goal((1.0, [0.1, 0.2], [0.0, 9.0])), INVALID_GOAL, "joint2 velocity 9.0000 rad/s exceeds"),
    (goal((1.0, [0.1, 0.2]), joints=("joint1",)), INVALID_JOINTS, "leaves out joint2"),
])
def test_invalid_goals_are_rejected_before_anything_moves(bad, code, message):
    r = Run()
    before = r.q().copy()
    with pytest.raises(GoalRejected) as e:
        r.jtc.submit(bad, r.t)
    assert e.value.error_code == code and message in e.value.error_string
    r.step(0.2)
    assert r.q() == pytest.approx(before)


def test_old_stamps():
    r = Run()
    r.step(5.0)
    with pytest.raises(GoalRejected) as e:
        r.jtc.submit(goal((1.0, [0.1, 0.1]), stamp=r.t - 3.0), r.t)
    assert e.value.error_code == OLD_HEADER_TIMESTAMP
    # slightly old: its future points are kept
    g = r.jtc.submit(goal((0.5, [0.1, 0.1]), (1.0, [0.2, 0.2]), stamp=r.t - 0.7), r.t)
    r.step(0.4)
    assert g.status == "succeeded" and r.q() == pytest.approx([0.2, 0.2], abs=1e-9)


def test_a_new_goal_preempts_and_splices_without_a_jump():
    r = Run()
    g1 = r.jtc.submit(goal((2.0, [1.0, 1.0])), r.t)
    r.step(1.0)
    before = r.jtc.query_state(r.t).position.copy()
    g2 = r.jtc.submit(goal((1.0, [-0.5, 0.0])), r.t)
    assert g1.status == "canceled"
    r.step(DT)
    assert np.abs(r.q() - before).max() < 0.01          # continuous at the splice
    r.step(1.1)
    assert g2.status == "succeeded" and r.q() == pytest.approx([-0.5, 0.0], abs=1e-9)


def test_cancel_holds():
    r = Run()
    g = r.jtc.submit(goal((2.0, [1.0, 1.0])), r.t)
    r.step(1.0)
    r.jtc.cancel(g, r.t)
    held = r.q().copy()
    r.step(1.5)
    assert g.status == "canceled" and r.q() == pytest.approx(held, abs=1e-9)


def test_path_tolerance_abort_stops_and_holds():
    plant = Plant(limits=None)
    r = Run("ejtc", plant)
    g = r.jtc.submit(goal((0.2, [1.5, 0.0])), r.t)     # too fast for the PD: falls behind
    r.step(0.3)
    assert g.status == "aborted" and g.error_code == PATH_TOLERANCE_VIOLATED
    assert "joint1 path error" in g.error_string
    r.step(0.5)
    q = r.q().copy()
    r.step(0.5)
    assert np.abs(r.q() - q).max() < 1e-3               # stopped, holding


def test_goal_tolerance_violation():
    r = Run("vjtc")
    r.hw.joints["joint1"].limits.velocity = 0.2          # the plant cannot keep up
    g = r.jtc.submit(goal((0.5, [1.0, 0.0]), goal_tolerance={"joint1": (0.01, 0.0, 0.0)},
                          goal_time_tolerance=0.2), r.t)
    r.step(1.0)
    assert g.status == "aborted" and g.error_code == GOAL_TOLERANCE_VIOLATED
    assert "joint1 goal error" in g.error_string


def test_velocity_interface_tracks_with_feedforward():
    r = Run("vjtc")
    g = r.jtc.submit(goal((1.0, [0.6, -0.6], [0.0, 0.0])), r.t)
    r.step(1.2)
    assert g.status == "succeeded" and r.q() == pytest.approx([0.6, -0.6], abs=0.005)


def test_manager_conflicts_strictness_and_hold_on_release():
    r = Run()
    other = r.cm.load("j1")
    with pytest.raises(ControlError, match=r"Resource conflict on \[joint1\]. Controllers = \[j1, jtc\]"):
        r.cm.switch(["j1"], [])
    with pytest.raises(ControlError, match="cannot start 'nope': not loaded"):
        r.cm.switch(["nope"], ["jtc"], strictness=STRICT)
    r.jtc.submit(goal((1.0, [0.8, 0.8])), r.t)
    r.step(0.5)
    r.cm.switch(["j1"], ["jtc"], strictness=BEST_EFFORT)
    r.step(DT)
    q2 = r.hw.joints["joint2"].position
    r.step(0.5)                                          # joint2 released by jtc, claimed by nobody
    assert r.hw.joints["joint2"].position == pytest.approx(q2) and r.hw.joints["joint2"].active == "position"
    assert [(n, s) for n, s, _, _ in r.cm.list()] == [("jtc", "stopped"), ("j1", "running")]
    with pytest.raises(ControlError, match="running: stop it before unloading"):
        r.cm.unload("j1")
    assert other is r.cm.controllers["j1"].controller


def test_third_party_controller_by_module_path():
    PARAMS["custom"] = {"type": "modbot_control.controllers.trajectory:JointTrajectoryController",
                        "joints": ["joint2"]}
    r = Run("custom")
    assert r.cm.list()[0][2] == "modbot_control.controllers.trajectory:JointTrajectoryController"
    with pytest.raises(ControlError, match="unknown controller type 'nope/Nope'"):
        PARAMS["bad"] = {"type": "nope/Nope", "joints": ["joint1"]}
        r.cm.load("bad")


class FaultyPlant(Plant):
    """The plant with the fault reporting of the servo bus (DynamixelHW.pop_faults)."""

    def __init__(self):
        super().__init__()
        self.pending_faults = []

    def pop_faults(self):
        faults, self.pending_faults = self.pending_faults, []
        return faults


def test_a_hardware_fault_stops_the_controllers_and_every_joint_holds():
    plant = FaultyPlant()
    r = Run(plant=plant)
    logged = []
    r.cm.log = logged.append
    g = r.jtc.submit(goal((2.0, [1.0, -1.0])), r.t)
    r.step(0.5)
    plant.pending_faults.append(ControlError("servo ID 2 (joint2): overload error"))
    r.step(DT)
    held = r.q().copy()
    r.step(0.5)
    assert r.cm.controllers["jtc"].state == "stopped" and g.status == "canceled"      # PREEMPTED, as upstream
    assert r.q() == pytest.approx(held, abs=1e-9)                       # nothing moves after the fault
    assert all(j.active == "position" for j in plant.joints.values())
    assert any("overload" in line for line in logged) and any("hold" in line for line in logged)


@pytest.mark.parametrize("name", ["jtc", "vjtc", "ejtc"])
def test_a_positions_only_goal_ends_at_rest_on_its_goal(name):
    r = Run(name, Plant(limits=None) if name == "ejtc" else None)
    g = r.jtc.submit(goal((0.5, [0.2, -0.1]), (1.0, [0.4, -0.3])), r.t)
    r.step(1.0)
    assert r.jtc.query_state(r.t - DT).velocity == pytest.approx([0.4, -0.4])       # moving before the end
    r.step(1.0)
    assert g.status == "succeeded"
    end = r.jtc.query_state(r.t)
    assert end.position == pytest.approx([0.4, -0.3]) and not end.velocity.any() and not end.acceleration.any()
    assert r.q() == pytest.approx([0.4, -0.3], abs=1e-3)


def test_an_empty_trajectory_stops_the_arm_and_preempts_the_goal():
    r = Run("vjtc")
    g = r.jtc.submit(goal((2.0, [1.0, 1.0])), r.t)
    r.step(1.0)
    stop = r.jtc.submit(TrajectoryGoal([], []), r.t)
    assert g.status == "canceled" and stop.status == "succeeded"
    r.step(0.2)
    held = r.q().copy()
    r.step(1.0)
    assert r.q() == pytest.approx(held, abs=1e-3) and held[0] < 0.7


def test_joints_a_partial_goal_leaves_out_keep_their_trajectory():
    PARAMS["partial"] = dict(PARAMS["jtc"], allow_partial_joints_goal=True)
    r = Run("partial")
    r.jtc.submit(goal((2.0, [1.0, 1.0])), r.t)
    t0 = r.t
    r.step(0.5)
    expected = [r.jtc.query_state(t0 + dt).position[1] for dt in (1.0, 1.5, 2.0)]
    g = r.jtc.submit(goal((0.5, [-0.2]), joints=("joint1",)), r.t)
    for dt, q2 in zip((1.0, 1.5, 2.0), expected):
        assert r.jtc.query_state(t0 + dt).position[1] == pytest.approx(q2)
    r.step(2.0)
    assert g.status == "succeeded" and r.q() == pytest.approx([-0.2, 1.0], abs=1e-9)


def test_past_points_are_dropped_and_unknown_tolerances_ignored():
    r = Run()
    g = r.jtc.submit(goal((-0.5, [0.9, 0.9]), (0.0, [0.8, 0.8]), (0.5, [0.3, 0.2]),
                          goal_tolerance={"jointX": (0.01, 0.0, 0.0)}), r.t)
    assert g.status == "active"
    assert any("dropped 1 of 3 point(s)" in w for w in g.warnings)
    assert any("'jointX'" in w for w in g.warnings)
    r.step(0.6)
    assert g.status == "succeeded" and r.q() == pytest.approx([0.3, 0.2], abs=1e-9)


def test_a_controller_stopped_mid_goal_preempts_it():
    r = Run()
    g = r.jtc.submit(goal((2.0, [1.0, 1.0])), r.t)
    r.step(0.5)
    r.cm.switch([], ["jtc"])
    r.step(DT)
    assert g.status == "canceled" and g.error_string == "controller stopped"


def test_with_a_start_grid_goals_that_arrive_apart_in_one_frame_give_the_same_motion():
    """start_grid: a goal stamped "now" starts at the next multiple of it, so the motion does not
    depend on when in the frame it arrived (the simulated cell repeats, issue 18)."""
    PARAMS["grid"] = dict(PARAMS["jtc"], start_grid=0.02)
    try:
        paths = []
        for arrival in (0.101, 0.107, 0.119):
            r = Run("grid")
            r.step(arrival - r.t)
            g = r.jtc.submit(goal((0.3, [0.2, -0.1])), r.t)
            path = []
            while r.t < 0.6:
                r.step()
                if r.t > 0.1195:                  # after the last arrival, from the grid point on
                    path.extend(r.q())
            assert g.status == "succeeded" and path[:2] == pytest.approx([0.0, 0.0], abs=1e-12)
            paths.append(path)
        assert len(paths[0]) == len(paths[1]) == len(paths[2])
        assert paths[0] == pytest.approx(paths[1], abs=1e-12) and paths[0] == pytest.approx(paths[2], abs=1e-12)
    finally:
        del PARAMS["grid"]


def test_a_bad_start_grid_is_refused():
    PARAMS["grid"] = dict(PARAMS["jtc"], start_grid=-0.02)
    try:
        with pytest.raises(ControlError, match="start_grid must be a number of seconds >= 0"):
            Run("grid")
    finally:
        del PARAMS["grid"]
