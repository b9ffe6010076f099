"""The GripperCommand server's core against the real driver and the firmware emulator on a pty."""
import doctest
import math
import os
import threading
import time

import pytest

import modbot_gripper.server as server
from modbot_description import load_library
from modbot_gripper import GripperDriver, GripperError
from modbot_gripper import firmware as fw
from modbot_gripper.emulator import STALL_A, IDLE_A, Emulator, gripper_kinematics
from modbot_gripper.server import (ABORTED, PREEMPTED, SUCCEEDED, EffortCalibration, GoalRejected, GripperConfig,
                                   GripperCore, GripperHardware, ServoCurrentModel, TorqueLoad, lever_arm)

KIN = gripper_kinematics()
STALL_TORQUE = float(load_library().gripper.servo["stall_torque"])
CAL = EffortCalibration.for_gripper(KIN, ServoCurrentModel(STALL_TORQUE))
W_OPEN = KIN.opening(0.0)


def make_core(emulator, port=None, **config):
    # the emulator is a thread of this process: a reply can be late on a loaded machine
    driver = GripperDriver(port or emulator.port, timeout=0.5, retries=1, boot_timeout=1.0)
    core = GripperCore(driver, KIN, CAL, GripperConfig(**config))
    core.connect()
    return core


@pytest.fixture
def rig():
    with Emulator(seed=3, init_settle_s=0.05) as emulator:
        core = make_core(emulator)
        yield emulator, core
        core.driver.close()


@pytest.fixture
def slow():
    """An emulator whose set-point slews at 60 deg/s, so that a full stroke takes 3 s."""
    with Emulator(seed=4, init_settle_s=0.05, slew_deg_s=60.0) as emulator:
        core = make_core(emulator)
        yield emulator, core
        core.driver.close()


# --- calibration (no emulator) -------------------------------------------------------------------
def test_the_lever_arm_is_the_virtual_work_of_both_fingertips():
    # Independently of `opening`: one fingertip's x against the crank angle, times the
    # servo -> crank ratio, and twice that for the two fingers.
    ratio = (KIN.crank_closed - KIN.crank_open) / math.radians(KIN.servo_closed - KIN.servo_open)
    for servo_deg in (10.0, 60.0, 114.0, 170.0):
        th2 = KIN.crank_angle(servo_deg)
        h = 1e-6
        xa = KIN.fourbar.solve(th2 - h)[3].real
        xb = KIN.fourbar.solve(th2 + h)[3].real
        per_finger = abs(xb - xa) / (2 * h)                  # m of fingertip travel per rad of crank
        assert lever_arm(KIN, servo_deg) == pytest.approx(2 * per_finger * abs(ratio), rel=1e-4)


def test_the_calibration_is_linear_and_bounds_the_grip_force_over_the_whole_stroke():
    levers = [lever_arm(KIN, s) for s in range(0, 181)]
    assert CAL.lever_m == pytest.approx(min(levers), rel=1e-3)
    assert CAL.lever_m == pytest.approx(8.16e-3, abs=0.01e-3)          # near the open toggle
    assert lever_arm(KIN, 180.0) == pytest.approx(18.2e-3, abs=0.05e-3)
    k_tau = STALL_TORQUE / (STALL_A - IDLE_A)                           # the emulator's current model
    for force in (45.0, 84.0, 140.0):
        threshold, note = CAL.threshold_for(force)
        assert note == ""
        assert threshold == pytest.approx(IDLE_A + force * CAL.lever_m / k_tau)
        # the grip force that threshold holds at any contact angle is at most max_effort
        assert max(CAL.force_for(threshold, s) for s in range(0, 181)) == pytest.approx(force, rel=2e-3)
        assert CAL.force_for(threshold, 180.0) == pytest.approx(force * CAL.lever_m / lever_arm(KIN, 180.0))
    assert CAL.force_limit(STALL_A) == pytest.approx(STALL_TORQUE / CAL.lever_m)
    assert CAL.threshold_for(0.0) == (fw.THRESHOLD_A, "")


def test_efforts_outside_what_the_current_can_tell_are_clamped_with_a_reason():
    low, why = CAL.threshold_for(5.0)
    assert low == server.MIN_THRESHOLD_A and "below the 41.5 N" in why and "using 0.4 A" in why
    high, why = CAL.threshold_for(500.0)
    assert high == server.MAX_THRESHOLD_A and "above the 148.0 N" in why


def test_inconsistent_current_settings_are_refused():
    with pytest.raises(GripperError, match=r"min threshold \(0.4 A\) <= default threshold \(0.3 A\)"):
        GripperCore(None, KIN, EffortCalibration(CAL.lever_m, CAL.load, default_threshold_a=0.3))
    with pytest.raises(GripperError, match=r"max threshold \(1.6 A\) < stall \(1.5 A\)"):
        EffortCalibration(CAL.lever_m, CAL.load, max_threshold_a=1.6).check()
    with pytest.raises(GripperError, match="open angle 100 deg and close angle 90 deg"):
        GripperCore(None, KIN, CAL, GripperConfig(open_deg=100.0, close_deg=90.0))


def test_the_docstring_examples_hold():
    assert doctest.testmod(server).failed == 0


# --- planning ------------------------------------------------------------------------------------
def test_goals_outside_the_reachable_opening_are_rejected_naming_the_range():
    core = GripperCore(None, KIN, CAL)
    for bad in (0.06, -0.01, float("nan"), float("inf")):
        with pytest.raises(GoalRejected, match=r"outside the gripper's reachable opening \[0.0000, 0.0447\] m"):
            core.plan(bad, 0.0)
    with pytest.raises(GoalRejected, match="max_effort -1.0 N must be >= 0"):
        core.plan(0.02, -1.0)
    narrow = GripperCore(None, KIN, CAL, GripperConfig(open_deg=30.0, close_deg=150.0))
    with pytest.raises(GoalRejected, match=r"\[0.0094, 0.0399\] m"):
        narrow.plan(0.005, 0.0)


def test_a_plan_maps_the_opening_through_the_four_bar():
    core = GripperCore(None, KIN, CAL)
    plan = core.plan(0.020, 60.0)
    assert plan.target_deg == pytest.approx(KIN.servo_for_opening(0.020))
    assert KIN.opening(plan.target_deg) == pytest.approx(0.020, abs=1e-9)
    assert plan.threshold_a == pytest.approx(CAL.threshold_for(60.0)[0]) and not plan.full_close
    assert core.plan(0.0, 0.0).full_close and core.plan(0.0, 0.0).target_deg == pytest.approx(180.0)
    edge = core.plan(W_OPEN + 0.0005, 0.0)                    # within goal_tolerance: clamped
    assert edge.position == W_OPEN and edge.target_deg == pytest.approx(0.0, abs=1e-6)


# --- goals against the emulator --------------------------------------------------------------------
def test_closing_on_an_object_succeeds_stalled_and_holds_it(rig):
    emulator, core = rig
    emulator.set_object(0.020)
    outcome = core.execute(core.plan(0.0, 100.0))
    assert outcome.status == SUCCEEDED, outcome.text
    assert outcome.result.stalled and not outcome.result.reached_goal
    assert 0.017 <= outcome.result.position <= 0.0201           # the held set-point is a little past contact
    assert outcome.result.effort > 20.0
    assert outcome.text.startswith("gripped at") and "threshold" in outcome.text
    assert emulator.physical_angle_deg == pytest.approx(KIN.servo_for_opening(0.020))
    time.sleep(0.2)
    assert core.driver.read_state().commanded_deg < 125.0         # held on the object, not driven to 180 deg


def test_the_held_grip_force_follows_max_effort(rig):
    """After the current stop the firmware regulates the hold to the threshold, so ``max_effort``
    bounds the force that the fingers hold, not just the current at which they stop."""
    emulator, core = rig
    emulator.set_object(0.020)
    band = fw.HOLD_BAND_MA / 1000 + 0.03                         # hysteresis, plus 3 sigma of noise
    result, steady = {}, {}
    for max_effort in (45.0, 140.0):
        assert core.execute(core.open_plan()).status == SUCCEEDED
        plan = core.plan(0.0, max_effort)
        outcome = core.execute(plan)
        assert outcome.status == SUCCEEDED and outcome.result.stalled, outcome.text
        first = core.last_state                                   # the state the result was judged on
        assert first.current_a <= plan.threshold_a + 0.03           # STALLED comes once the hold has settled
        assert outcome.result.effort <= CAL.force_for(plan.threshold_a + 0.03, first.angle_deg)
        assert outcome.result.effort <= max_effort                  # the calibration's upper bound
        # the steady hold, half a second of firmware time later
        while core.driver.read_state().uptime_s < first.uptime_s + 0.5:
            time.sleep(0.02)
        states = [core.driver.read_state() for _ in range(10)]
        assert all(s.stalled for s in states)
        current = sum(s.current_a for s in states) / len(states)
        assert plan.threshold_a - band <= current <= plan.threshold_a + 0.01
        effort = sum(core.status(s).effort for s in states) / len(states)
        assert CAL.force_for(plan.threshold_a - band, states[-1].angle_deg) <= effort
        assert effort <= CAL.force_for(plan.threshold_a + 0.01, states[-1].angle_deg) and effort <= max_effort
        assert emulator.physical_angle_deg == pytest.approx(KIN.servo_for_opening(0.020))   # still on the object
        result[max_effort], steady[max_effort] = outcome.result.effort, effort
    assert result[45.0] < result[140.0] and steady[45.0] < steady[140.0]
    assert steady[140.0] > 2 * steady[45.0]


def test_a_grip_within_the_goal_tolerance_also_reports_reached_goal():
    with Emulator(seed=6, init_settle_s=0.05) as emulator:
        core = make_core(emulator, goal_tolerance=0.003)
        emulator.set_object(0.020)
        outcome = core.execute(core.plan(0.017, 30.0))            # 30 N: the 0.4 A floor, an early stop
        core.driver.close()
    assert outcome.status == SUCCEEDED and outcome.result.stalled and outcome.result.reached_goal
    assert abs(outcome.result.position - 0.017) <= 0.003


def test_closing_fully_on_nothing_aborts_with_nothing_gripped(rig):
    emulator, core = rig
    started = time.monotonic()
    outcome = core.execute(core.plan(0.0, 0.0))
    assert outcome.status == ABORTED
    assert outcome.result.reached_goal and not outcome.result.stalled
    assert outcome.text.startswith("nothing gripped: the fingers closed fully (0.0 mm)")
    assert outcome.result.position == pytest.approx(0.0, abs=1e-6)
    assert time.monotonic() - started >= 0.9 * 180.0 / fw.SLEW_DEG_S       # it waited for the whole stroke


def test_a_partial_close_and_an_open_succeed_at_their_angles(rig):
    emulator, core = rig
    outcome = core.execute(core.plan(0.030, 0.0))
    assert (outcome.status, outcome.result.reached_goal, outcome.result.stalled) == (SUCCEEDED, True, False)
    assert outcome.result.position == pytest.approx(0.030, abs=2e-4)
    assert KIN.opening(emulator.physical_angle_deg) == pytest.approx(0.030, abs=2e-4)
    opened = core.execute(core.open_plan())
    assert opened.status == SUCCEEDED and opened.result.position == pytest.approx(W_OPEN)
    assert emulator.physical_angle_deg == 0.0


def test_the_close_request_grips_with_the_default_threshold(rig):
    emulator, core = rig
    emulator.set_object(0.030)
    outcome = core.execute(core.close_plan())
    assert outcome.status == SUCCEEDED and outcome.result.stalled
    assert core.last_state.threshold_a == fw.THRESHOLD_A


def test_feedback_comes_at_a_steady_rate(slow):
    emulator, core = slow
    stamps = []
    outcome = core.execute(core.plan(0.0, 0.0), feedback=lambda s: stamps.append((time.monotonic(), s.position)))
    assert outcome.status == ABORTED                               # nothing between the fingers
    gaps = [b[0] - a[0] for a, b in zip(stamps, stamps[1:])]
    # 10 Hz over the 3 s close; the median gap, as wall-clock gaps get jitter on a loaded machine
    assert len(stamps) >= 10 and sorted(gaps)[len(gaps) // 2] == pytest.approx(0.1, abs=0.05)
    positions = [p for _, p in stamps]
    assert positions[0] > 0.04 and positions[-1] < 0.005 and positions == sorted(positions, reverse=True)


def test_a_new_goal_preempts_the_running_one(slow):
    emulator, core = slow
    first = {}
    worker = threading.Thread(target=lambda: first.update(o=core.execute(core.plan(0.0, 0.0))))
    worker.start()
    time.sleep(0.5)
    second = core.execute(core.plan(0.040, 0.0))
    worker.join(2.0)
    assert first["o"].status == PREEMPTED and "newer goal" in first["o"].text
    assert second.status == SUCCEEDED and second.result.position == pytest.approx(0.040, abs=2e-4)


def test_a_cancel_holds_the_fingers_where_they_are(slow):
    emulator, core = slow
    cancel = threading.Event()
    threading.Timer(0.8, cancel.set).start()
    outcome = core.execute(core.plan(0.0, 0.0), cancelled=cancel.is_set)
    assert outcome.status == PREEMPTED and outcome.text.startswith("canceled: holding at")
    time.sleep(0.05)
    held = emulator.physical_angle_deg
    assert 20.0 < held < 80.0
    time.sleep(0.5)
    assert emulator.physical_angle_deg == pytest.approx(held, abs=0.5)


def test_a_motion_that_does_not_finish_is_aborted_after_the_goal_timeout():
    with Emulator(seed=5, init_settle_s=0.05, slew_deg_s=20.0) as emulator:
        core = make_core(emulator, goal_timeout=0.5)
        outcome = core.execute(core.plan(0.0, 0.0))
        core.driver.close()
    assert outcome.status == ABORTED and "within the 0.5 s goal timeout" in outcome.text


def test_a_silent_gripper_aborts_the_goal_after_the_state_timeout_and_says_why(slow):
    emulator, core = slow
    timer = threading.Timer(0.3, emulator.stop_answering)
    timer.start()
    started = time.monotonic()
    outcome = core.execute(core.plan(0.0, 0.0))
    elapsed = time.monotonic() - started
    assert outcome.status == ABORTED
    assert outcome.text.startswith(f"no commanded angle and current from the gripper on {emulator.port} "
                                   "within the 1 s timeout")
    assert "no STATE reply to READ" in outcome.text
    assert elapsed >= 1.2                                          # 0.3 s of motion + the 1 s timeout
    emulator.stop_answering(False)
    assert core.poll() is not None                                 # the link recovers by itself


def test_an_unplug_aborts_the_goal_and_the_server_reconnects_when_the_port_is_back(slow, tmp_path):
    emulator, core = slow
    link = tmp_path / "ttyGRIPPER"                                # a stable name, as udev gives one
    os.symlink(emulator.port, link)
    core.driver.close()
    core = make_core(emulator, port=str(link), reconnect_interval=0.2)
    def unplug():                                                 # the device node goes, then the line
        os.remove(link)
        emulator.disconnect()

    threading.Timer(0.4, unplug).start()
    outcome = core.execute(core.plan(0.0, 0.0))
    assert outcome.status == ABORTED
    assert "within the 1 s timeout" in outcome.text and "was it unplugged?" in outcome.text
    assert not core.driver.is_open
    refused = core.execute(core.plan(0.02, 0.0))                  # while unplugged: at once, with the reason
    assert refused.status == ABORTED and refused.text.startswith("the gripper is not connected: cannot open")
    restarted = time.monotonic()
    os.symlink(emulator.reconnect(), link)
    deadline = restarted + 60.0                                   # a hang detector
    while core.poll() is None:
        assert time.monotonic() < deadline, "the core did not reconnect"
        time.sleep(0.05)
    assert core.driver.is_open and core.last_state.uptime_s <= time.monotonic() - restarted   # a restarted gripper
    again = core.execute(core.plan(0.030, 0.0))
    assert again.status == SUCCEEDED
    core.driver.close()


def test_the_finger_joints_follow_the_servo_angle(rig):
    emulator, core = rig
    core.execute(core.plan(0.025, 0.0))
    angles = core.joint_positions()
    expected = KIN.joint_angles(core.last_state.angle_deg)
    assert set(angles) == {"base_ll2_joint", "ll2_ll3_joint", "base_ll4_joint",
                           "base_rl2_joint", "rl2_rl3_joint", "base_rl4_joint"}
    assert angles == pytest.approx(expected) and abs(angles["base_ll2_joint"]) > 0.1


# --- the driver interface ------------------------------------------------------------------------
class SimLikeDriver:
    """A second driver behind `GripperHardware`: a servo whose load signal is its torque (N·m).

    It stops itself when the torque exceeds the threshold, as the interface asks of every driver.
    """

    port = "sim:gripper_servo"

    def __init__(self, contact_deg=None, stiffness_nm_per_deg=0.2):
        self.contact_deg, self.k = contact_deg, stiffness_nm_per_deg
        self.is_open, self.angle, self.target, self.threshold = False, 0.0, 0.0, 0.5
        self.stalled, self.t0 = False, time.monotonic()

    def open(self):
        self.is_open = True

    def close(self):
        self.is_open = False

    def command(self, angle_deg, current_threshold_a=None):
        self.target, self.stalled = angle_deg, False
        self.threshold = self.threshold if current_threshold_a is None else current_threshold_a
        return self.read_state()

    def read_state(self):
        if not self.stalled and self.angle != self.target:
            step = math.copysign(min(10.0, abs(self.target - self.angle)), self.target - self.angle)
            self.angle += step
            torque = self.k * (self.angle - self.contact_deg) if self.contact_deg is not None else 0.0
            if torque > self.threshold:
                self.target, self.stalled = self.angle, True
        torque = max(0.0, self.k * (self.angle - self.contact_deg)) if self.contact_deg is not None else 0.0
        moving = self.angle != self.target
        return server_state(self.target, self.angle, torque, self.threshold, moving, self.stalled,
                            not moving and not self.stalled, time.monotonic() - self.t0)


def server_state(*fields):
    from modbot_gripper.driver import GripperState
    return GripperState(*fields, stamp=time.monotonic())


def test_a_second_driver_with_a_torque_load_sits_behind_the_same_interface():
    assert isinstance(GripperDriver("/dev/null"), GripperHardware)
    driver = SimLikeDriver(contact_deg=KIN.servo_for_opening(0.025))
    assert isinstance(driver, GripperHardware)
    cal = EffortCalibration.for_gripper(KIN, TorqueLoad(STALL_TORQUE), default_threshold_a=0.6,
                                        min_threshold_a=0.05, max_threshold_a=1.2)
    core = GripperCore(driver, KIN, cal, GripperConfig(poll_period=0.001))
    core.connect()
    plan = core.plan(0.0, 50.0)
    assert plan.threshold_a == pytest.approx(50.0 * CAL.lever_m)          # N·m: the torque itself
    outcome = core.execute(plan)
    assert outcome.status == SUCCEEDED and outcome.result.stalled
    assert "load torque exceeded the" in outcome.text and "N m threshold" in outcome.text
    assert outcome.result.effort == pytest.approx(driver.k * (driver.angle - driver.contact_deg)
                                                  / lever_arm(KIN, driver.angle))
    driver.contact_deg = None
    assert core.execute(core.plan(0.0, 0.0)).text.startswith("nothing gripped")
