"""The joint trajectory controller (thesis §5.2.4, §5.3.3; ros_controllers' joint_trajectory_controller).

It takes ``FollowJointTrajectory`` goals (here as plain ``TrajectoryGoal`` data; the ROS adapter
converts messages), interpolates them (``modbot_kdl.trajectory``: linear, cubic or quintic by the
fields given), and commands each joint through one interface:

* position: the desired position;
* velocity: ``velocity_ff · q̇d + PID(e, ė)`` — the PD outer loop with velocity feed-forward around
  the servo's own velocity loop of Figs. 5.6/5.7 (``velocity_ff`` defaults to 1 here, 0 in
  ros_controllers);
* effort: ``PID(e, ė)``; the computed torque controller (``computed_torque.py``) replaces this law.

Behaviour is ros_controllers' with its known faults fixed: every goal is checked before anything
moves (joint names, sizes, NaN, strictly increasing times, positions and velocities within the
URDF limits) and rejected with the offending point and joint named; points already in the past
(negative ``time_from_start`` included) are dropped with a warning and the goal runs if any point
remains; a goal whose points are all in the past gets OLD_HEADER_TIMESTAMP when it has a stamp
(INVALID_GOAL with stamp 0, "now"); a trajectory with no points (on ``~command`` or as a goal) stops
the arm where it is and preempts the running goal; the joints a partial goal leaves out keep
following their trajectory; tolerances for joints the controller does not have are ignored with a
warning; after a path- or goal-tolerance abort the arm stops and holds its measured position;
starting never jumps (desired := measured); after its last point a trajectory holds the end
position at rest (``modbot_kdl.trajectory``). ``constraints/goal_time`` defaults to 0.5 s (0 in
ros_controllers, the cause of many spurious GOAL_TOLERANCE_VIOLATED aborts). The velocity and
effort laws' PID integrals (``gains/<j>/i``) restart with each new goal, when it starts.
``start_grid`` (s, default 0: on arrival) makes a goal stamped 0 ("now") start at the next multiple
of it of the loop's time: in simulation, where the gripper's firmware decides on the same 20 ms
grid (``gripper_servo.py``), a goal that arrives a little later then gives the same motion from a
settled arm, only a frame later (issue 18), where a start on arrival would shift it against the
gripper's decisions by the delivery latency.
"""
import math
import threading
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Tuple

import numpy as np

from modbot_control.controller import Controller
from modbot_control.controllers.pid import Pid
from modbot_control.errors import ControlError
from modbot_kdl.trajectory import Segment, State, Trajectory, TrajectoryPoint, combine

SUCCESSFUL, INVALID_GOAL, INVALID_JOINTS, OLD_HEADER_TIMESTAMP = 0, -1, -2, -3
PATH_TOLERANCE_VIOLATED, GOAL_TOLERANCE_VIOLATED = -4, -5


@dataclass
class TrajectoryGoal:
    joint_names: List[str]
    points: List[TrajectoryPoint]
    stamp: float = 0.0                                  # s; 0 = start now
    path_tolerance: Dict[str, Tuple[float, float, float]] = field(default_factory=dict)
    goal_tolerance: Dict[str, Tuple[float, float, float]] = field(default_factory=dict)
    goal_time_tolerance: float = 0.0                    # s; 0 = the controller's default


class GoalRejected(ControlError):
    def __init__(self, error_code, error_string):
        super().__init__(error_string)
        self.error_code, self.error_string = error_code, error_string


@dataclass
class ActiveGoal:
    """A goal being executed; ``status`` and the result are set by the control loop."""

    goal: TrajectoryGoal
    end_time: float
    path_tol: np.ndarray            # joints x 3 (position, velocity, acceleration); ≤ 0 = not checked
    goal_tol: np.ndarray
    goal_time: float
    status: str = "active"          # active | succeeded | aborted | canceled
    error_code: int = SUCCESSFUL
    error_string: str = ""
    warnings: List[str] = field(default_factory=list)       # what was ignored or dropped, for the log

    @property
    def done(self):
        return self.status != "active"


class JointTrajectoryController(Controller):
    type_name = "modbot_control/JointTrajectoryController"
    ros_adapter = "modbot_control.controllers.trajectory_ros:JointTrajectoryControllerRos"
    default_interface = "position"

    def __init__(self, name, hw, params, context=None):
        super().__init__(name, hw, params, context)
        self.joints = self.joint_list()
        self.interface = self.param("hardware_interface", self.default_interface)
        if self.interface not in ("position", "velocity", "effort"):
            raise ControlError(f"controller '{name}': /{name}/hardware_interface must be position, velocity "
                               f"or effort, got {self.interface!r}")
        self.claims = {j: self.interface for j in self.joints}
        n = len(self.joints)
        self.limits = [hw.joints[j].limits for j in self.joints]
        c = self.param("constraints", {}) or {}
        self.goal_time = float(c.get("goal_time", 0.5))
        self.stopped_velocity_tolerance = float(c.get("stopped_velocity_tolerance", 0.01))
        self.default_path = np.zeros((n, 3))
        self.default_goal = np.zeros((n, 3))
        for k, j in enumerate(self.joints):
            jc = c.get(j, {}) or {}
            self.default_path[k, 0] = float(jc.get("trajectory", 0.0))
            self.default_goal[k, 0] = float(jc.get("goal", 0.0))
            self.default_goal[k, 1] = self.stopped_velocity_tolerance
        self.stop_trajectory_duration = float(self.param("stop_trajectory_duration", 0.0))
        self.start_grid = self.param("start_grid", 0.0)
        if isinstance(self.start_grid, bool) or not isinstance(self.start_grid, (int, float)) or \
                not (math.isfinite(self.start_grid) and self.start_grid >= 0):
            raise ControlError(f"controller '{name}': /{name}/start_grid must be a number of seconds >= 0, "
                               f"got {self.start_grid!r}")
        self.allow_partial = bool(self.param("allow_partial_joints_goal", False))
        self.state_publish_rate = float(self.param("state_publish_rate", 50.0))
        self.action_monitor_rate = float(self.param("action_monitor_rate", 20.0))
        self._init_law()
        self._lock = threading.Lock()
        self._trajectory = Trajectory.hold(np.zeros(n))
        self._goal: Optional[ActiveGoal] = None
        self._new_goal = None       # set by submit to the new goal's start: the loop restarts the law's integrals then
        self.last = None            # (time, desired, actual, error) of the last cycle
        self.time = 0.0
        self.running = False

    # the control law
    def _init_law(self):
        if self.interface == "position":
            return
        gains = self.param("gains", required=True)
        self.pids = []
        for j in self.joints:
            if not isinstance(gains, dict) or j not in gains:
                raise ControlError(f"controller '{self.name}': /{self.name}/gains/{j} is required "
                                   f"for the {self.interface} interface")
            self.pids.append(Pid.from_params(gains[j], f"/{self.name}/gains/{j}"))
        ff = self.param("velocity_ff", {}) or {}
        default_ff = 1.0 if self.interface == "velocity" else 0.0
        self.velocity_ff = np.array([float(ff.get(j, default_ff)) for j in self.joints])

    def reset_law(self):
        """Forget the law's integrals (on starting and on each new goal)."""
        for pid in getattr(self, "pids", []):
            pid.reset()

    def command(self, desired, actual, period):
        """Joint commands for one cycle on the controller's interface."""
        if self.interface == "position":
            return desired.position
        e, ed = desired.position - actual.position, desired.velocity - actual.velocity
        u = np.array([pid.compute(e[k], ed[k], period) for k, pid in enumerate(self.pids)])
        return self.velocity_ff * desired.velocity + u if self.interface == "velocity" else u

    def _measured(self):
        j = [self.hw.joints[n] for n in self.joints]
        return State(np.array([h.position for h in j]), np.array([h.velocity for h in j]), np.zeros(len(j)))

    # lifecycle
    def starting(self, time):
        actual = self._measured()
        with self._lock:
            self._trajectory = Trajectory.hold(actual.position)
            self._goal = None
        self.reset_law()
        self.time = time
        self.running = True

    def stopping(self, time):
        self.running = False
        with self._lock:
            if self._goal is not None and not self._goal.done:
                self._finish(self._goal, "canceled", SUCCESSFUL, "controller stopped")

    def update(self, time, period):
        self.time = time
        actual = self._measured()
        with self._lock:
            desired = self._trajectory.sample(time)
            goal = self._goal
            new_goal = self._new_goal is not None and time >= self._new_goal - 1e-9
            if new_goal:
                self._new_goal = None
        if new_goal:
            self.reset_law()
        error = State(desired.position - actual.position, desired.velocity - actual.velocity,
                      desired.acceleration - actual.acceleration)
        cmd = self.command(desired, actual, period)
        for k, j in enumerate(self.joints):
            self.hw.joints[j].set_command(self.interface, cmd[k])
        self.last = (time, desired, actual, error)
        if goal is not None and not goal.done:
            self._check(goal, time, actual, error)

    def _check(self, goal, time, actual, error):
        if time < goal.end_time:
            bad = self._violation(goal.path_tol, error)
            if bad:
                self._abort_and_hold(goal, PATH_TOLERANCE_VIOLATED, f"{bad[0]} path error {bad[1]:.4g} "
                                     f"{bad[2]} exceeds the tolerance {bad[3]:.4g}", actual)
            return
        bad = self._violation(goal.goal_tol, error, actual)
        if not bad:
            with self._lock:
                self._finish(goal, "succeeded", SUCCESSFUL, "")
        elif time > goal.end_time + goal.goal_time:
            self._abort_and_hold(goal, GOAL_TOLERANCE_VIOLATED, f"{bad[0]} goal error {bad[1]:.4g} {bad[2]} "
                                 f"exceeds the tolerance {bad[3]:.4g} {goal.goal_time:g} s after the trajectory end",
                                 actual)

    def _violation(self, tol, error, actual=None):
        """(joint, error, quantity, tolerance) of the first violated tolerance, or None."""
        for k, j in enumerate(self.joints):
            values = (error.position[k], error.velocity[k] if actual is None else actual.velocity[k],
                      error.acceleration[k])
            for q, (value, t) in enumerate(zip(values, tol[k])):
                if t > 0 and (q < 2 or actual is None) and abs(value) > t:
                    return j, abs(value), ("rad (position)", "rad/s (velocity)", "rad/s² (acceleration)")[q], t
        return None

    def _abort_and_hold(self, goal, code, message, actual):
        with self._lock:
            self._trajectory = Trajectory.hold(actual.position)
            self._finish(goal, "aborted", code, message)

    def _finish(self, goal, status, code, message):
        goal.status, goal.error_code, goal.error_string = status, code, message
        if self._goal is goal:
            self._goal = None

    # goals (called from other threads)
    def submit(self, goal: TrajectoryGoal, now: float) -> ActiveGoal:
        """Accept a goal (replacing the current one at ``now``) or raise GoalRejected saying why.
        A goal without points stops the arm and preempts the running goal."""
        if not self.running:
            raise GoalRejected(INVALID_GOAL, f"controller '{self.name}' is not running")
        if not goal.points:
            self.stop(now)
            done = ActiveGoal(goal, now, self.default_path, self.default_goal, 0.0)
            self._finish(done, "succeeded", SUCCESSFUL, "empty trajectory: stopped, holding")
            return done
        index = self._check_joints(goal.joint_names)
        points = self._check_points(goal, index)
        start = goal.stamp if goal.stamp > 0 else self._start_now(now)
        future = [p for p in points if start + p[0] > now + 1e-12]
        if not future:
            raise GoalRejected(OLD_HEADER_TIMESTAMP if goal.stamp > 0 else INVALID_GOAL,
                               f"all {len(points)} point(s) are in the past (trajectory start {start:.3f} s, "
                               f"now {now:.3f} s)")
        warnings = []
        past = sum(1 for p in points if start + p[0] < now - 1e-12)     # a t=0 point "now" goes silently
        if past:
            warnings.append(f"dropped {past} of {len(points)} point(s) already in the past "
                            f"(trajectory start {start:.3f} s, now {now:.3f} s)")
        path_tol = self._tolerances(goal.path_tolerance, self.default_path, "path", warnings)
        goal_tol = self._tolerances(goal.goal_tolerance, self.default_goal, "goal", warnings)
        goal_time = goal.goal_time_tolerance if goal.goal_time_tolerance > 0 else self.goal_time
        others = [k for k in range(len(self.joints)) if k not in index]
        path_tol[others] = goal_tol[others] = 0.0           # the goal answers for its own joints only
        with self._lock:
            old = self._trajectory
            splice = max(start, now)
            segments = [s if s.t1 <= splice else Segment(s.t0, splice, s.coeffs)
                        for s in old.segments if s.t0 < splice and s.t1 > now]
            if start > now and not segments:
                hold = old.sample(now)
                segments = [Segment.between(now, hold, splice, hold, 1)]
            previous, t_prev = old.sample(splice), splice
            for tfs, pos, vel, acc, order in future:
                t = start + tfs
                full = self._complete(old, t, index, pos, vel, acc)
                segments.append(Segment.between(t_prev, previous, t, full, order))
                previous, t_prev = full, t
            new = Trajectory(segments)
            self._trajectory = new if len(index) == len(self.joints) else combine(new, old, index, now)
            if self._goal is not None:
                self._finish(self._goal, "canceled", SUCCESSFUL, "preempted by a new goal")
            active = ActiveGoal(goal, t_prev, path_tol, goal_tol, goal_time, warnings=warnings)
            self._goal = active
            self._new_goal = max(start, now)
        return active

    def _start_now(self, now):
        """The start of a goal stamped 0 submitted at ``now``: now, or the next point of ``start_grid``."""
        if not self.start_grid:
            return now
        return (math.floor(now / self.start_grid + 1e-6) + 1) * self.start_grid

    def cancel(self, active, now):
        """Cancel a goal: the arm stops (over stop_trajectory_duration) and holds."""
        with self._lock:
            if self._goal is active and not active.done:
                self._finish(active, "canceled", SUCCESSFUL, "canceled")
                self._stop_locked(now)

    def stop(self, now):
        with self._lock:
            if self._goal is not None:
                self._finish(self._goal, "canceled", SUCCESSFUL, "stopped")
            self._stop_locked(now)

    def _stop_locked(self, now):
        s = self._trajectory.sample(now)
        T = self.stop_trajectory_duration
        if T <= 0:
            self._trajectory = Trajectory.hold(self._measured().position)
            return
        end = State(s.position + s.velocity * T / 2, np.zeros_like(s.position), np.zeros_like(s.position))
        self._trajectory = Trajectory([Segment.between(now, s, now + T, end, 5)])

    def query_state(self, t):
        """Desired position, velocity, acceleration at time t (the ~query_state service)."""
        with self._lock:
            return self._trajectory.sample(t)

    # validation
    def _check_joints(self, names):
        if not names:
            raise GoalRejected(INVALID_JOINTS, "the goal names no joints (but has points)")
        unknown = [n for n in names if n not in self.joints]
        if unknown or len(set(names)) != len(names):
            raise GoalRejected(INVALID_JOINTS, f"goal joints [{', '.join(names)}] do not match the controller's "
                                               f"[{', '.join(self.joints)}]")
        if len(names) != len(self.joints) and not self.allow_partial:
            missing = [j for j in self.joints if j not in names]
            raise GoalRejected(INVALID_JOINTS, f"goal leaves out {', '.join(missing)} and "
                                               f"/{self.name}/allow_partial_joints_goal is false")
        return [self.joints.index(n) for n in names]

    def _check_points(self, goal, index):
        n, out, t_prev = len(index), [], -math.inf
        for k, p in enumerate(goal.points):
            where = f"point {k}"
            if not math.isfinite(p.time_from_start) or p.time_from_start <= t_prev:
                raise GoalRejected(INVALID_GOAL, f"{where}: time_from_start {p.time_from_start} s is not after the "
                                                 f"previous point's (times must be strictly increasing)")
            t_prev = p.time_from_start
            if len(p.positions) != n:
                raise GoalRejected(INVALID_GOAL, f"{where}: {len(p.positions)} positions for {n} joints")
            for field_name, values in (("velocities", p.velocities), ("accelerations", p.accelerations)):
                if values and len(values) != n:
                    raise GoalRejected(INVALID_GOAL, f"{where}: {len(values)} {field_name} for {n} joints")
            if p.accelerations and not p.velocities:
                raise GoalRejected(INVALID_GOAL, f"{where}: accelerations without velocities")
            for field_name, values in (("position", p.positions), ("velocity", p.velocities),
                                       ("acceleration", p.accelerations)):
                for i, v in zip(index, values):
                    if not math.isfinite(v):
                        raise GoalRejected(INVALID_GOAL, f"{where}: {self.joints[i]} {field_name} is {v}")
            for i, q in zip(index, p.positions):
                lim = self.limits[i]
                if not lim.lower - 1e-9 <= q <= lim.upper + 1e-9:
                    raise GoalRejected(INVALID_GOAL, f"{where}: {self.joints[i]} position {q:.4f} rad is beyond "
                                                     f"its limits [{lim.lower:.4f}, {lim.upper:.4f}]")
            for i, v in zip(index, p.velocities):
                if abs(v) > self.limits[i].velocity + 1e-9:
                    raise GoalRejected(INVALID_GOAL, f"{where}: {self.joints[i]} velocity {v:.4f} rad/s exceeds "
                                                     f"its limit {self.limits[i].velocity:.4f}")
            order = 5 if p.accelerations else 3 if p.velocities else 1
            out.append((p.time_from_start, p.positions, p.velocities, p.accelerations, order))
        return out

    def _complete(self, old, t, index, pos, vel, acc):
        """A full-joint State at t: the goal's joints from the point, the others from the old trajectory."""
        s = old.sample(t)
        for k, i in enumerate(index):
            s.position[i] = pos[k]
            s.velocity[i] = vel[k] if vel else 0.0
            s.acceleration[i] = acc[k] if acc else 0.0
        return s

    def _tolerances(self, given, default, kind, warnings):
        tol = default.copy()
        for name, values in given.items():
            if name not in self.joints:
                warnings.append(f"ignored the {kind} tolerance for '{name}': not a joint of this controller")
                continue
            k = self.joints.index(name)
            for q, v in enumerate(values):
                if v > 0:
                    tol[k, q] = v
                elif v < 0:
                    tol[k, q] = 0.0           # −1 erases the tolerance
        return tol


class PositionJointTrajectoryController(JointTrajectoryController):
    type_name = "position_controllers/JointTrajectoryController"


class VelocityJointTrajectoryController(JointTrajectoryController):
    type_name = "velocity_controllers/JointTrajectoryController"
    default_interface = "velocity"


class EffortJointTrajectoryController(JointTrajectoryController):
    type_name = "effort_controllers/JointTrajectoryController"
    default_interface = "effort"
