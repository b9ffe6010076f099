"""ROS side of the gripper server: actionlib, services, ``~joint_states`` and parameters.

    rosrun modbot_gripper gripper_server _port:=/dev/ttyACM0
    rosrun modbot_gripper gripper_server _driver:=sim          # SimHW's gripper_servo

- ``~gripper_action`` (``/gripper/gripper_action``): ``control_msgs/GripperCommand`` (the
  workspace's control_msgs 1.5.2 package). A goal outside the reachable opening is *rejected*, and
  its status text names the range. A new goal, or a call of ``~open``/``~close``, preempts the
  running one. A cancel holds the fingers. Feedback comes every 1/``feedback_rate`` s. The status
  text of every result says what happened. The outcomes are in ``modbot_gripper.server``.
- ``~open``, ``~close`` (std_srvs/Trigger): open to ``open_angle``, or close fully to
  ``close_angle`` with the default threshold. ``success`` is false when the motion aborted, for
  instance with "nothing gripped".
- ``~joint_states`` (``/gripper/joint_states``): the six passive finger joints (four-bar kinematics
  of the servo angle), at ``publish_rate`` while states arrive. Not ``/joint_states``: the joint
  state controller merges them into its one stream (its ``source_list``), so ``/joint_states``
  carries every joint in every message; in simulation SimHW has the fingers itself.

Private parameters (defaults): ``driver`` (serial: the Arduino or its emulator on ``port``; sim:
the simulated gripper through ``gripper_controller``, `modbot_gripper.sim_driver_ros`, which lists
its own parameters and defaults; its thresholds are in N·m), ``port`` (/dev/ttyACM0), ``baud``
(115200), ``retry`` (false: a missing port at start-up is one line on stderr and exit code 2;
true: wait until it appears), ``reply_timeout`` (0.2 s per request), ``retries`` (2), ``boot_timeout`` (2.5 s),
``open_angle``/``close_angle`` (the four-bar's 0/180 deg), ``current_threshold`` (0.8 A, for
``max_effort`` = 0), ``min_current_threshold`` (0.4 A), ``max_current_threshold`` (1.4 A),
``idle_current`` (0.010 A), ``stall_current`` (1.5 A), ``stall_torque`` (the module library's
1.294 N·m), ``goal_tolerance`` (0.001 m), ``state_timeout`` (1.0 s), ``goal_timeout`` (5.0 s),
``poll_rate`` (50 Hz), ``feedback_rate`` (10 Hz), ``publish_rate`` (20 Hz),
``reconnect_interval`` (1.0 s); ``allow_stalling`` (unset: modbot's outcomes; true or false:
gripper_action_controller's, see ``server``) with ``stall_velocity_threshold`` (0.001 m/s) and
``stall_timeout`` (1.0 s).
"""
import sys
import threading
import time

import actionlib
import rospy
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger, TriggerResponse

from modbot_description import GripperKinematics, load_library
from modbot_description.ros_signals import init_node
from modbot_gripper.driver import GripperDriver
from modbot_gripper.errors import GripperError
from modbot_gripper.server import (ABORTED, SUCCEEDED, DEFAULT_THRESHOLD_A, IDLE_CURRENT_A, MAX_THRESHOLD_A,
                                   MIN_THRESHOLD_A, STALL_CURRENT_A, EffortCalibration, GoalRejected,
                                   GripperConfig, GripperCore, ServoCurrentModel)
from control_msgs.msg import GripperCommandAction, GripperCommandFeedback, GripperCommandResult


def _fields(msg, status):
    msg.position, msg.effort, msg.stalled, msg.reached_goal = (status.position, status.effort, status.stalled,
                                                               status.reached_goal)
    return msg


class GripperServerRos:
    """Wires a `GripperCore` to the action, the services and ``~joint_states``."""

    def __init__(self, core, publish_rate=20.0):
        self.core = core
        self.publish_rate = publish_rate
        self._cancels = {}                 # goal id -> threading.Event
        self._lock = threading.Lock()
        self.joint_pub = rospy.Publisher("~joint_states", JointState, queue_size=10)
        self.server = actionlib.ActionServer("~gripper_action", GripperCommandAction, self._on_goal,
                                             self._on_cancel, auto_start=False)
        self.open_srv = rospy.Service("~open", Trigger, lambda _: self._trigger(core.open_plan()))
        self.close_srv = rospy.Service("~close", Trigger, lambda _: self._trigger(core.close_plan()))
        self.server.start()
        self._thread = threading.Thread(target=self._publish_loop, name="gripper joint_states", daemon=True)
        self._thread.start()

    # --- action ---------------------------------------------------------------------------------
    def _result(self, state=None):
        state = state or self.core.last_state
        return _fields(GripperCommandResult(), self.core.status(state)) if state is not None else GripperCommandResult()

    def _on_goal(self, handle):
        command = handle.get_goal().command
        try:
            plan = self.core.plan(command.position, command.max_effort)
        except GoalRejected as e:
            rospy.logwarn(f"gripper goal rejected: {e}")
            handle.set_rejected(self._result(), str(e))
            return
        if plan.note:
            rospy.logwarn(f"gripper goal: {plan.note}")
        ticket = self.core.claim()         # in arrival order: this goal now preempts the running one
        cancel = threading.Event()
        with self._lock:
            self._cancels[handle.get_goal_id().id] = cancel
        handle.set_accepted(plan.note)
        threading.Thread(target=self._run_goal, args=(handle, plan, ticket, cancel), daemon=True,
                         name="gripper goal").start()

    def _run_goal(self, handle, plan, ticket, cancel):
        try:
            outcome = self.core.execute(
                plan, feedback=lambda s: handle.publish_feedback(_fields(GripperCommandFeedback(), s)),
                cancelled=cancel.is_set, ticket=ticket)
        except Exception as e:            # a bug must still end the goal, or the client waits forever
            rospy.logerr(f"gripper goal failed: {type(e).__name__}: {e}")
            handle.set_aborted(self._result(), f"internal error: {type(e).__name__}: {e}")
            return
        finally:
            with self._lock:
                self._cancels.pop(handle.get_goal_id().id, None)
        result = _fields(GripperCommandResult(), outcome.result)
        if outcome.status == SUCCEEDED:
            handle.set_succeeded(result, outcome.text)
        elif outcome.status == ABORTED:
            handle.set_aborted(result, outcome.text)
        else:
            handle.set_canceled(result, outcome.text)

    def _on_cancel(self, handle):
        with self._lock:
            cancel = self._cancels.get(handle.get_goal_id().id)
        if cancel is not None:
            cancel.set()

    # --- services and joint states --------------------------------------------------------------
    def _trigger(self, plan):
        outcome = self.core.execute(plan)
        return TriggerResponse(success=outcome.status == SUCCEEDED, message=outcome.text)

    def _publish_loop(self):
        period = 1.0 / self.publish_rate
        last_stamp = None
        next_time = time.monotonic()
        while not rospy.is_shutdown():
            self.core.poll()               # between goals; a running goal reads the state itself
            state = self.core.last_state
            if state is not None and state.stamp != last_stamp:
                last_stamp = state.stamp
                angles = self.core.joint_positions(state)
                msg = JointState(name=list(angles), position=list(angles.values()))
                msg.header.stamp = rospy.Time.now()
                try:
                    self.joint_pub.publish(msg)
                except rospy.ROSException:
                    break                  # shutting down
            next_time += period
            delay = next_time - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            else:
                next_time = time.monotonic()


# --- start-up ---------------------------------------------------------------------------------
def _param(name, default, kind=float):
    value = rospy.get_param(f"~{name}", default)
    try:
        if kind is bool:
            if isinstance(value, str):
                if value.lower() not in ("true", "false", "1", "0"):
                    raise ValueError(value)
                return value.lower() in ("true", "1")
            return bool(value)
        return kind(value)
    except (TypeError, ValueError):
        raise GripperError(f"parameter ~{name}: {value!r} is not a {kind.__name__}") from None


def _rate(name, default):
    rate = _param(name, default)
    if not rate > 0:
        raise GripperError(f"parameter ~{name} must be a positive rate in Hz, got {rate:g}")
    return rate


def build_from_params():
    """(core, driver, publish_rate, retry) from the node's private parameters; raises `GripperError`."""
    library = load_library().gripper
    kin = GripperKinematics(library.fourbar)
    config = GripperConfig(
        open_deg=_param("open_angle", kin.servo_open), close_deg=_param("close_angle", kin.servo_closed),
        goal_tolerance=_param("goal_tolerance", 0.001), state_timeout=_param("state_timeout", 1.0),
        goal_timeout=_param("goal_timeout", 5.0), poll_period=1.0 / _rate("poll_rate", 50.0),
        feedback_period=1.0 / _rate("feedback_rate", 10.0),
        reconnect_interval=_param("reconnect_interval", 1.0),
        allow_stalling=_param("allow_stalling", None, bool) if rospy.has_param("~allow_stalling") else None,
        stall_velocity_threshold=_param("stall_velocity_threshold", 0.001), stall_timeout=_param("stall_timeout", 1.0))
    config.check(kin)
    stall_torque = _param("stall_torque", float(library.servo["stall_torque"]))
    kind = _param("driver", "serial", str)
    if kind == "sim":
        from modbot_gripper import sim_driver_ros
        load, thresholds, driver = sim_driver_ros.from_params(_param, stall_torque)
    elif kind == "serial":
        load = ServoCurrentModel(stall_torque, idle_a=_param("idle_current", IDLE_CURRENT_A),
                                 stall_a=_param("stall_current", STALL_CURRENT_A))
        thresholds = (DEFAULT_THRESHOLD_A, MIN_THRESHOLD_A, MAX_THRESHOLD_A)
        driver = GripperDriver(_param("port", "/dev/ttyACM0", str), baud=_param("baud", 115200, int),
                               timeout=_param("reply_timeout", 0.2), retries=_param("retries", 2, int),
                               boot_timeout=_param("boot_timeout", 2.5))
    else:
        raise GripperError(f"parameter ~driver: {kind!r} is neither serial nor sim")
    calibration = EffortCalibration.for_gripper(
        kin, load, config.open_deg, config.close_deg,
        default_threshold_a=_param("current_threshold", thresholds[0]),
        min_threshold_a=_param("min_current_threshold", thresholds[1]),
        max_threshold_a=_param("max_current_threshold", thresholds[2]))
    core = GripperCore(driver, kin, calibration, config, log=_rospy_log)
    return core, driver, _rate("publish_rate", 20.0), _param("retry", False, bool)


def _rospy_log(level, msg):
    (rospy.logerr if level >= 40 else rospy.logwarn if level >= 30 else rospy.loginfo)(msg)


def main(node_name="gripper"):
    """The gripper_server node. Returns the exit code: 2 for a bad parameter or a missing gripper."""
    init_node(node_name)
    try:
        core, driver, publish_rate, retry = build_from_params()
    except GripperError as e:
        print(f"gripper_server: {e}", file=sys.stderr, flush=True)
        return 2
    warned = False
    while not rospy.is_shutdown():
        try:
            core.connect()
            break
        except GripperError as e:
            if not retry:
                hint = "is the gripper plugged in?" if isinstance(driver, GripperDriver) else "is the simulation up?"
                print(f"gripper_server: {e} ({hint} _retry:=true waits for it)", file=sys.stderr, flush=True)
                return 2
            if not warned:
                rospy.logwarn(f"{e}; retrying every {core.config.reconnect_interval:g} s (~retry is true)")
                warned = True
            deadline = time.monotonic() + core.config.reconnect_interval
            while time.monotonic() < deadline and not rospy.is_shutdown():
                time.sleep(0.05)
    if rospy.is_shutdown():
        driver.close()
        return 0
    info, cal = driver.info, core.cal
    u = cal.load.unit
    node = GripperServerRos(core, publish_rate)
    what = (f"firmware {info.firmware_version[0]}.{info.firmware_version[1]}, protocol v{info.protocol_version}"
            if isinstance(driver, GripperDriver) else driver.describe())
    rospy.loginfo(f"gripper: serving {rospy.resolve_name(node.server.ns)} on {driver.port} ({what}); opening "
                  f"[{core.min_opening * 1e3:.1f}, {core.max_opening * 1e3:.1f}] mm; max_effort -> {cal.load.name} "
                  f"{cal.load.idle_a:g} {u} + {cal.amps_per_newton * 1e3:.2f} m{u}/N, clamped to "
                  f"[{cal.min_threshold_a:g}, {cal.max_threshold_a:g}] {u}, 0 -> {cal.default_threshold_a:g} {u}")
    try:
        rospy.spin()
    finally:
        driver.close()
    return 0
