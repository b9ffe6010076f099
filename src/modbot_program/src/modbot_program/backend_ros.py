"""The runner's ROS backend: the planner's PTP/LIN services and the gripper's action.

The node must already be
initialised (``rospy.init_node``) before a `RosBackend` is made. `prepare` (the runner calls it
before the first step) waits up to ``timeout`` for what the program needs: the planner's
services and the controller's cancel topic when it moves, the gripper's action when it grips.

* ``PTP P`` → ``/planner/ptp`` (``modbot_msgs/Ptp``) with a JOINT goal (the point's joint
  names and values), ``velocity_scaling = VEL / 100`` and ``execute = true``.
* ``LIN P`` → ``/planner/lin`` (``modbot_msgs/Lin``) with a POSE goal (the point's tip pose:
  ``link`` and the pose in the base frame, ``frame_id`` empty), or, for a point taught as joint
  values only, a JOINT goal whose pose the planner takes by forward kinematics; ``speed = VEL / 100 ×
  max_cartesian_speed`` (the planner's ``/planner/max_cartesian_speed``, default 0.25 m/s),
  ``allow_partial = false`` and ``execute = true``: a line the planner cannot finish does not run.
* ``GRIP OPEN`` / ``GRIP CLOSE`` → a goal on ``/gripper/gripper_action``
  (``control_msgs/GripperCommand``): opening `OPEN_OPENING` m or 0 m, ``max_effort`` (0: the
  gripper's default threshold). SUCCEEDED is success (a close that holds an object succeeds with
  ``stalled``). ABORTED on a close with the fingers fully closed and nothing stalled (the
  server's "nothing gripped") is `NothingGripped`; any other ABORTED, a rejection or no result
  within ``gripper_timeout`` is a `BackendError`.
* ``stop()`` publishes a cancel-everything ``actionlib_msgs/GoalID`` (empty id, zero stamp) on
  the trajectory controller's ``follow_joint_trajectory/cancel``: the controller stops and holds
  its position, whoever sent the goal (here the planner). The gripper's goals are cancelled
  too (the fingers hold). While an interrupted planner call is still running (it may still be
  planning and about to execute), the cancel is repeated every `CANCEL_PERIOD` s until the call
  returns, so a trajectory sent after the stop is cancelled as well.

The planner is called through `MotionClient` (``client``: one to share, e.g. the panel's; else
one of its own on ``planner`` and ``controller``), which watches the runner's cancel event while
a call blocks. WAIT uses ROS time (``/clock`` under ``use_sim_time``).
"""
import math
import threading
import time

import actionlib
import rospy
from actionlib import CommState
from actionlib_msgs.msg import GoalStatus

from control_msgs.msg import GripperCommand, GripperCommandAction, GripperCommandGoal
from modbot_kdl.conversions_ros import pose_stamped
from modbot_msgs.msg import MotionGoal
from modbot_program.client_ros import MotionClient
from modbot_program.runner import BackendError, MotionBackend, NothingGripped

OPEN_OPENING = 0.0447           # m: the gripper's full opening (four-bar at the open angle, 0.04468 m)
DEFAULT_MAX_CARTESIAN_SPEED = 0.25  # m/s: the planner's default ~max_cartesian_speed
_STATE_NAMES = {v: k for k, v in vars(GoalStatus).items() if k.isupper() and isinstance(v, int)}


class RosBackend(MotionBackend):
    """`MotionBackend` over the planner services and the gripper action (see the module docstring).

    ``planner``: the planner node's namespace; ``controller``: the trajectory controller whose
    goals ``stop`` cancels; ``timeout``: how long to wait for each server to appear (s);
    ``gripper_effort``: max_effort of the grips (N, 0: the gripper's default);
    ``max_cartesian_speed``: m/s for LIN's 100 % (None: the planner's parameter); ``client``: a
    `MotionClient` to share (then ``planner`` and ``controller`` are its own).
    """

    def __init__(self, planner="/planner", gripper_action="/gripper/gripper_action", controller="/arm_controller",
                 timeout=10.0, gripper_open=OPEN_OPENING, gripper_effort=0.0, gripper_timeout=10.0,
                 max_cartesian_speed=None, client=None):
        self.client = client or MotionClient(planner, controller, timeout=timeout, wait=False)
        self.planner, self.controller = self.client.ns, self.client.controller
        self.gripper_action = gripper_action
        self.timeout = float(timeout)
        self.gripper_open = float(gripper_open)
        self.gripper_effort = float(gripper_effort)
        self.gripper_timeout = float(gripper_timeout)
        self._gripper = None
        self._lock = threading.Lock()
        self._max_cartesian_speed = max_cartesian_speed
        self.max_cartesian_speed = None            # m/s, read from the planner in prepare()

    # --- MotionBackend ----------------------------------------------------------------------
    def prepare(self, program):
        """Wait for what the program needs: the planner and the controller (motions), the gripper;
        refuse, before anything moves, a PTP point taught for joints the controller does not move."""
        kinds = program.kinds()
        if kinds & {"PTP", "LIN"}:
            self._connect_planner()
        joints = rospy.get_param(f"{self.controller}/joints", None) if "PTP" in kinds else None
        for action in program.actions() if joints else ():
            if action.kind == "PTP" and sorted(action.point.joint_names) != sorted(joints):
                raise BackendError(f"line {action.line}, column {action.column}: point {action.point_name!r} holds "
                                   f"joints {', '.join(action.point.joint_names)}, but {self.controller} moves "
                                   f"{', '.join(joints)}: teach it on this robot")
        if "GRIP" in kinds:
            self._gripper_client()

    def ptp(self, point, velocity, cancel):
        if self.max_cartesian_speed is None:      # not prepared: check the graph now
            self._connect_planner()
        goal = MotionGoal(type=MotionGoal.JOINT, joint_names=list(point.joint_names), positions=list(point.positions))
        self.client.ptp(goal, velocity_scaling=velocity / 100.0, acceleration_scaling=0.0, cancel=cancel)

    def lin(self, point, velocity, cancel):
        if self.max_cartesian_speed is None:
            self._connect_planner()
        if point.pose is None:             # taught as joint values only: the planner takes the pose by FK
            goal = MotionGoal(type=MotionGoal.JOINT, joint_names=list(point.joint_names),
                              positions=list(point.positions))
        else:                              # frame_id empty: the base frame
            goal = MotionGoal(type=MotionGoal.POSE, pose=pose_stamped(point.pose.position, point.pose.orientation, ""),
                              link=point.pose.link)
        self.client.lin(goal, speed=velocity / 100.0 * self.max_cartesian_speed, allow_partial=False, cancel=cancel)

    def grip(self, command, cancel):
        client = self._gripper_client()
        position = self.gripper_open if command == "OPEN" else 0.0
        if cancel.is_set():
            return
        # an ActionClient's goal handle tracks its state from before the goal is sent, so a result
        # that comes back at once (an OPEN of an open gripper) is never lost; a SimpleActionClient
        # drops the transitions that arrive before its send_goal returns, and would wait forever
        # the result wakes this thread (no polling sleep that would start the next action later)
        done = threading.Event()
        handle = client.send_goal(GripperCommandGoal(command=GripperCommand(position=position,
                                                                            max_effort=self.gripper_effort)),
                                  transition_cb=lambda gh: gh.get_comm_state() == CommState.DONE and done.set())
        deadline = time.monotonic() + self.gripper_timeout
        while handle.get_comm_state() != CommState.DONE:
            if cancel.is_set():
                handle.cancel()
                done.wait(1.0)
                return
            if time.monotonic() > deadline or rospy.is_shutdown():
                handle.cancel()
                raise BackendError(f"gripper: no result within {self.gripper_timeout:g} s")
            done.wait(0.01)
        state, result, text = handle.get_goal_status(), handle.get_result(), handle.get_goal_status_text()
        if state == GoalStatus.SUCCEEDED:
            return
        if (state == GoalStatus.ABORTED and command == "CLOSE" and result is not None and result.reached_goal
                and not result.stalled):
            raise NothingGripped(f"gripper: {text or 'nothing gripped'}")
        raise BackendError(f"gripper {command.lower()}: {_STATE_NAMES.get(state, state)}"
                           + (f": {text}" if text else ""))

    def wait(self, seconds, cancel):
        start = rospy.get_time()
        while True:
            waited = rospy.get_time() - start
            if waited >= seconds or rospy.is_shutdown():
                return min(max(waited, 0.0), seconds)
            if cancel.wait(min(0.02, seconds - waited)):
                return max(rospy.get_time() - start, 0.0)

    def stop(self):
        self.client.cancel()
        with self._lock:
            gripper = self._gripper
        if gripper is not None:
            gripper.cancel_all_goals()

    def close(self):
        self.client.close()

    # --- helpers ----------------------------------------------------------------------------
    def _connect_planner(self):
        self.client.wait_for_planner(("ptp", "lin"), self.timeout)
        speed = self._max_cartesian_speed
        if speed is None:                          # the planner sets its parameter when it starts
            speed = rospy.get_param(f"{self.planner}/max_cartesian_speed", DEFAULT_MAX_CARTESIAN_SPEED)
        try:
            self.max_cartesian_speed = float(speed)
        except (TypeError, ValueError):
            self.max_cartesian_speed = float("nan")
        if not (math.isfinite(self.max_cartesian_speed) and self.max_cartesian_speed > 0):
            raise BackendError(f"max_cartesian_speed must be a positive number of m/s, got {speed!r}")
        self.client.wait_for_controller(self.timeout)

    def _gripper_client(self):
        with self._lock:
            if self._gripper is None:
                client = actionlib.ActionClient(self.gripper_action, GripperCommandAction)
                if not client.wait_for_server(rospy.Duration(self.timeout)):
                    raise BackendError(f"no gripper action server at {self.gripper_action} within "
                                       f"{self.timeout:g} s: start it with rosrun modbot_gripper gripper_server")
                self._gripper = client
            return self._gripper
