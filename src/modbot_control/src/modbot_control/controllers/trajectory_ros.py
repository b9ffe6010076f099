"""ROS side of the joint trajectory controller: the joint_trajectory_controller API.

``~follow_joint_trajectory`` (actionlib, FollowJointTrajectory), ``~command`` (JointTrajectory,
preempts the active goal), ``~state`` (JointTrajectoryControllerState at ``state_publish_rate``),
``~query_state`` (QueryTrajectoryState). ``actual`` and ``error`` leave ``accelerations`` empty, as
ros_controllers does: the acceleration is not measured. Feedback and results go out at ``action_monitor_rate``
from a thread of their own; the control law runs in the manager's loop. The action's status
(actionlib's ``actionlib_status_frequency``, 5 Hz of ROS time) goes out from that thread too,
instead of actionlib's ``rospy.Timer``: in simulation a sim-time timer's thread wakes at every
/clock (rospy notifies every sim-time sleeper of each time update), 100 times a second.
"""
import threading
import time as _time

import actionlib
import rospy
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from modbot_control.controllers.joint_state import Throttle
from modbot_control.controllers.trajectory import GoalRejected, TrajectoryGoal, TrajectoryPoint
from control_msgs.msg import (FollowJointTrajectoryAction, FollowJointTrajectoryFeedback,
                              FollowJointTrajectoryResult, JointTrajectoryControllerState)
from control_msgs.srv import QueryTrajectoryState, QueryTrajectoryStateResponse


def goal_from_msg(trajectory, path_tolerance=(), goal_tolerance=(), goal_time_tolerance=None):
    """TrajectoryGoal from a trajectory_msgs/JointTrajectory (+ the action goal's tolerances)."""
    return TrajectoryGoal(
        joint_names=list(trajectory.joint_names),
        points=[TrajectoryPoint(p.time_from_start.to_sec(), list(p.positions), list(p.velocities),
                                list(p.accelerations)) for p in trajectory.points],
        stamp=trajectory.header.stamp.to_sec(),
        path_tolerance={t.name: (t.position, t.velocity, t.acceleration) for t in path_tolerance},
        goal_tolerance={t.name: (t.position, t.velocity, t.acceleration) for t in goal_tolerance},
        goal_time_tolerance=goal_time_tolerance.to_sec() if goal_time_tolerance is not None else 0.0)


def point(state, accelerations=True):
    """A JointTrajectoryPoint of a State; ``accelerations=False`` leaves them empty (not measured)."""
    p = JointTrajectoryPoint()
    p.positions, p.velocities = list(state.position), list(state.velocity)
    p.accelerations = list(state.acceleration) if accelerations else []
    return p


class JointTrajectoryControllerRos:
    def __init__(self, controller, namespace):
        self.c, self.ns = controller, namespace
        self._handles = []                     # (goal handle, ActiveGoal)
        self._lock = threading.Lock()
        self.state_pub = rospy.Publisher(f"{namespace}/state", JointTrajectoryControllerState, queue_size=1)
        self.server = actionlib.ActionServer(f"{namespace}/follow_joint_trajectory", FollowJointTrajectoryAction,
                                             self._on_goal, self._on_cancel, auto_start=False)
        self.server.start()
        if self.server.status_timer is not None:           # the monitor thread publishes the status
            self.server.status_timer.shutdown()
        self._status = Throttle(self.server.status_frequency) if self.server.status_frequency > 0 else None
        self.command_sub = rospy.Subscriber(f"{namespace}/command", JointTrajectory, self._on_command, queue_size=1)
        self.query_srv = rospy.Service(f"{namespace}/query_state", QueryTrajectoryState, self._on_query)
        self._running = True
        self._thread = threading.Thread(target=self._monitor, name=f"{namespace} monitor", daemon=True)
        self._thread.start()

    def _on_goal(self, handle):
        g = handle.get_goal()
        goal = goal_from_msg(g.trajectory, g.path_tolerance, g.goal_tolerance, g.goal_time_tolerance)
        try:
            active = self.c.submit(goal, self.c.time)
        except GoalRejected as e:
            rospy.logwarn(f"{self.ns}: goal rejected: {e.error_string}")
            handle.set_rejected(FollowJointTrajectoryResult(error_code=e.error_code, error_string=e.error_string),
                                e.error_string)
            return
        self._warn(active)
        handle.set_accepted()
        with self._lock:
            self._handles.append((handle, active))

    def _on_cancel(self, handle):
        with self._lock:
            active = next((a for h, a in self._handles if h == handle), None)
        if active is not None:
            self.c.cancel(active, self.c.time)

    def _on_command(self, msg):
        try:
            self._warn(self.c.submit(goal_from_msg(msg), self.c.time))
        except GoalRejected as e:
            rospy.logwarn(f"{self.ns}/command: trajectory rejected: {e.error_string}")

    def _warn(self, active):
        for warning in active.warnings:
            rospy.logwarn(f"{self.ns}: {warning}")

    def _on_query(self, request):
        s = self.c.query_state(request.time.to_sec())
        return QueryTrajectoryStateResponse(name=list(self.c.joints), position=list(s.position),
                                            velocity=list(s.velocity), acceleration=list(s.acceleration))

    def _monitor(self):
        next_state = 0.0
        period = 1.0 / max(self.c.action_monitor_rate, 1e-3)
        while self._running and not rospy.is_shutdown():
            last = self.c.last
            now = _time.monotonic()
            if last is not None and self.c.state_publish_rate > 0 and now >= next_state:
                if self.state_pub.get_num_connections():        # a message only for someone to read
                    self.state_pub.publish(self._state_msg(JointTrajectoryControllerState, last))
                next_state = now + 1.0 / self.c.state_publish_rate
            if self._status is not None and self._status.due(rospy.get_time()):
                self.server.publish_status_async(None)
            with self._lock:
                handles = list(self._handles)
            for handle, active in handles:
                if not active.done:
                    if last is not None:
                        handle.publish_feedback(self._state_msg(FollowJointTrajectoryFeedback, last))
                    continue
                result = FollowJointTrajectoryResult(error_code=active.error_code, error_string=active.error_string)
                if active.status == "succeeded":
                    handle.set_succeeded(result)
                elif active.status == "aborted":
                    handle.set_aborted(result, active.error_string)
                else:
                    handle.set_canceled(result, active.error_string)
                with self._lock:
                    self._handles.remove((handle, active))
            _time.sleep(min(period, 1.0 / max(self.c.state_publish_rate, 1e-3),
                            self._status.period if self._status is not None else period))

    def _state_msg(self, cls, last):
        t, desired, actual, error = last
        msg = cls()
        msg.header.stamp = rospy.Time.from_sec(t)
        msg.joint_names = list(self.c.joints)
        msg.desired, msg.actual, msg.error = point(desired), point(actual, False), point(error, False)
        return msg

    def shutdown(self):
        """Unregister everything (the controller is being unloaded); open goals are aborted."""
        self._running = False
        self._thread.join(timeout=1.0)
        with self._lock:
            for handle, _ in self._handles:
                handle.set_aborted(FollowJointTrajectoryResult(error_string="controller unloaded"), "controller unloaded")
            self._handles.clear()
        for endpoint in (self.command_sub, self.state_pub, self.server.goal_sub, self.server.cancel_sub,
                         self.server.status_pub, self.server.result_pub, self.server.feedback_pub):
            endpoint.unregister()
        self.query_srv.shutdown()
