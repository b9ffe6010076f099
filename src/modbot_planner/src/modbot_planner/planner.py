"""``Planner``: the motion planning core a node wraps (thesis §5.4.2, the flow chart of Fig. 5.12).

task goal → IK with random re-seeding (goals.py) → RRTConnect + simplification in joint space (RRT*,
the thesis' planner, by name) with self- and world-collision checking (planning.py, collision.py) → time parameterization within the joint limits
(timing.py) → a ``JointTrajectory`` for the trajectory controller. Plus Pilz-style PTP and LIN.

>>> planner = Planner.from_config("thesis_3dof")                      # doctest: +SKIP
>>> planner.scene.add_box("crate", (0.1, 0.1, 0.2), (0.25, 0.1, 0.1))  # doctest: +SKIP
>>> plan = planner.plan([0, 0, 0], JointGoal([1.2, -0.4, 0.9]))       # doctest: +SKIP
>>> plan.message                                                       # doctest: +SKIP
'RRTConnect to the joint goal: solved after 0.05 s, 2 waypoints, 1.55 rad, 1.26 s'

API (every call takes the start state ``q`` explicitly: the node passes ``/joint_states``):

* ``plan(start, goal, planner="RRTConnect", time_budget=5.0, velocity_scaling=1.0,
  acceleration_scaling=1.0)`` → ``MotionPlan``; ``goal``: ``JointGoal``, ``PoseGoal``,
  ``NamedGoal`` (or a name, or joint values);
* ``ptp(start, goal, velocity_scaling=1.0, acceleration_scaling=1.0, ...)`` → ``MotionPlan``: the
  straight joint-space line, all joints synchronised; if it collides, planned around with
  RRTConnect (``planned_around``);
* ``lin(start, goal, speed=0.1, link=None, acceleration_scaling=1.0, allow_partial=False)`` →
  ``MotionPlan`` with ``fraction``; short of 1 it raises ``PlanningError`` (the partial plan in
  ``error.plan``) unless ``allow_partial``;
* the scene: ``scene`` (``PlanningScene``: add_box / add_sphere / add_cylinder / add_plane /
  remove / clear / names), ``attach(name, q, ...)``, ``detach(name, q)``;
* ``check_state(q)``, ``contacts(q)``, ``distance(q)``, ``hold_gripper(servo_deg)``;
* ``check_trajectory(trajectory)``: a trajectory from elsewhere (``/planner/execute``) put in the
  planner's joint order and held to what the planner's own trajectories meet: the joint limits
  (between the points too), the velocity and acceleration limits of the cubics the controller
  interpolates, and certification against the current scene.

Ranges (``docs/guide/safety.md``): scalings in [0.01, 1] (timing.py), ``time_budget`` in (0, 60]
s, LIN ``speed`` in [0.01, 1] × ``max_cartesian_speed``, LIN lines of at most 1,000 steps
(motions.py), trajectories of at most ``MAX_GRID`` intervals.

To the controller, send each point's positions and velocities (and ``time_from_start``): with
them a joint_trajectory_controller interpolates cubics, which reproduce the planned motion
exactly and within every limit; sending the accelerations too makes it interpolate quintics that
round off the acceleration steps and can overshoot a limit (timing.py).

Every failure is a ``PlanningError`` whose message is the one line a user should see: no IK for
the goal, goal in collision, start in collision (with the pair), time budget exceeded, LIN stopped
at fraction f because of a jump / collision / singularity / no IK at a named pose.

The returned trajectory is **certified**: sampled where the controller will really go (the cubics
between its points, blends included) with at most 5 mm of motion of any robot point between two
checked states. The planner's motion checks (``CollisionChecker.motion_valid``) keep the padding
plus half their spacing at their states, so no state between them — those certification samples
on the same straight segment — comes closer than the padding (issue 19: at the bare padding a
segment the simplifier pulled tight against a box passed them and failed certification). A
blend that collides is narrowed (at last the corner is passed at rest); a straight segment that
still collides (a self pair, or within half a step of a waypoint) is re-planned locally with
RRTConnect at the resolution where OMPL's checks are as fine as the certification's
(``certified_resolution``) and spliced in (``repairs``). A path that 5 local re-plans do not fix,
or whose local re-plan finds nothing (RRT*'s path, checked at OMPL's coarser resolution, can leave
a waypoint nearer an obstacle than ``motion_valid``'s margin), is planned afresh once.
"""
import math
import time
from dataclasses import dataclass
from typing import Dict, List, Optional

import numpy as np

from modbot_description import ConfigError, RobotDescription
from modbot_description.robot import ACM_SAMPLES
from modbot_kdl.errors import ModelError
from modbot_kdl.model import RobotModel
from modbot_kdl.trajectory import cubic
from modbot_planner.collision import DEFAULT_MAX_STEP, DEFAULT_PADDING, CollisionChecker, MotionCollision
from modbot_planner.errors import PlanningError
from modbot_planner.goals import JointGoal, NamedGoal, PoseGoal, describe_pose, goal_mode, ik_solutions
from modbot_planner.motions import CartesianLine, follow_line, stop_message
from modbot_planner.planning import DEFAULT_PLANNER, DEFAULT_RESOLUTION, path_length, plan_path, resolve_planner
from modbot_planner.scene import PlanningScene
from modbot_planner.timing import (DEFAULT_ACCELERATION, DEFAULT_PATH_TOLERANCE, MAX_GRID, MIN_SCALING,
                                   JointTrajectory, TrajectoryPoint, check_scaling, cubic_extremes,
                                   cubic_position_bounds, distinct, joint_limits, parameterize_polyline,
                                   time_parameterize_samples)

class _Unrepaired(PlanningError):
    """Certification found a collision that the local re-plans did not fix (or could not plan)."""


MAX_CARTESIAN_SPEED = 0.25          # m/s (the node's ~max_cartesian_speed)
MAX_CARTESIAN_ACCELERATION = 1.0    # m/s²
MAX_ANGULAR_SPEED = 1.57            # rad/s (Pilz cartesian_limits max_rot_vel)
MAX_ANGULAR_ACCELERATION = 3.14     # rad/s²
REPAIRS = 5                         # local re-plans when certification fails on a straight part,
REPAIR_BUDGET = 2.0                 # each within this time (s)
MAX_TIME_BUDGET = 60.0              # s: the longest a plan may search
LIMIT_TOLERANCE = 1e-6              # relative: a supplied trajectory may exceed a limit by this much,
TIME_RESOLUTION = 1e-9              # and by what rounding its times to ROS's nanoseconds can change,
ROUNDING_TOLERANCE = 0.01           # that at most 1 % of the limit
PLAN_STEP = 0.005                   # m of robot motion between the states of the planner's motion checks (= certify)


@dataclass
class MotionPlan:
    """A planned motion: the trajectory to execute and what happened on the way."""
    kind: str                           # "plan" | "ptp" | "lin"
    trajectory: JointTrajectory
    waypoints: List[np.ndarray]         # the joint-space path (plan/ptp: polyline; lin: IK samples)
    message: str                        # one line for the user
    stop: str                           # plan: converged|budget|solved; ptp: straight or the planner's;
    #                                     lin: complete|jump|collision|singularity|no_ik
    planner: Optional[str] = None
    planned_around: bool = False        # PTP: the straight line collided
    fraction: float = 1.0               # LIN: share of the line achieved
    position_only: bool = False         # LIN / pose goal on a chain of < 6 joints
    time_to_first_solution: float = 0.0  # s
    planning_time: float = 0.0          # s: goal IK + search + simplification + timing + certification
    first_length: float = 0.0           # rad: the planner's first solution
    planned_length: float = 0.0         # rad: when the search stopped
    path_length: float = 0.0            # rad: the simplified path
    checks: int = 0                     # validity checks during the request
    resolution: float = DEFAULT_RESOLUTION
    repairs: int = 0                    # segments re-planned because they failed certification

    @property
    def complete(self):
        return self.fraction >= 1.0


def check_time_budget(time_budget):
    if not (isinstance(time_budget, (int, float)) and 0 < time_budget <= MAX_TIME_BUDGET):
        raise PlanningError(f"time_budget must be in (0, {MAX_TIME_BUDGET:g}] s, got {time_budget!r}")


def _single_point(names, q):
    z = np.zeros(len(q))
    return JointTrajectory(list(names), [TrajectoryPoint(0.0, np.array(q, float), z, z.copy())])


class Planner:
    """Collision-aware planning for one robot in a planning scene.

    ``robot``: a ``RobotDescription`` (or the URDF XML it is made of). ``tip_link``: the link pose
    goals and LIN refer to by default. ``acm``: a CollisionMatrix (default: the description's: its
    SRDF's, else generated once, ``acm_samples`` states, seed 0). ``gripper``: the gripper
    kinematics (default: the description's, modbot's gripper if the URDF has its finger joints);
    ``gripper_servo_deg``: the servo angle the fingers are held at (default: open, all finger
    joints 0). Limits: URDF velocity and ``DEFAULT_ACCELERATION`` unless given (rad/s, rad/s²,
    one value or one per joint). ``named_points``: name → joint values.
    """

    def __init__(self, robot, tip_link="tool0", acm=None, gripper=None, gripper_servo_deg=None,
                 padding=DEFAULT_PADDING, velocity_limits=None, acceleration_limits=None, named_points=None,
                 resolution=DEFAULT_RESOLUTION, max_step=DEFAULT_MAX_STEP, path_tolerance=DEFAULT_PATH_TOLERANCE,
                 max_cartesian_speed=MAX_CARTESIAN_SPEED, max_cartesian_acceleration=MAX_CARTESIAN_ACCELERATION,
                 max_angular_speed=MAX_ANGULAR_SPEED, max_angular_acceleration=MAX_ANGULAR_ACCELERATION,
                 acm_samples=ACM_SAMPLES, seed=None):
        try:
            self.description = robot if isinstance(robot, RobotDescription) else RobotDescription(robot)
            self.model = RobotModel.from_urdf(self.description.urdf, None, tip_link)
        except (ConfigError, ModelError) as e:
            raise PlanningError(f"robot description: {e}") from None
        self.urdf = self.description.urdf
        self.joint_names = list(self.model.joint_names)
        self.n = self.model.n
        self._models = {self.model.tip_link: self.model}
        self.gripper = gripper if gripper is not None else self.description.gripper
        self.acm = acm if acm is not None else self.description.acm(acm_samples)
        self.scene = PlanningScene()
        self.checker = CollisionChecker(self.description, self.joint_names, self.acm, self.scene, None, padding, max_step=max_step)
        if gripper_servo_deg is not None:
            self.hold_gripper(gripper_servo_deg)
        vel = self.model.velocity_limits if velocity_limits is None else velocity_limits
        acc = DEFAULT_ACCELERATION if acceleration_limits is None else acceleration_limits
        self.velocity_limits, self.acceleration_limits = joint_limits(vel, acc, self.n, self.joint_names)
        self.named_points: Dict[str, np.ndarray] = {}
        for name, q in (named_points or {}).items():
            self.add_named_point(name, q)
        self.resolution = resolution
        self.path_tolerance = path_tolerance
        self.max_cartesian_speed = max_cartesian_speed
        self.max_cartesian_acceleration = max_cartesian_acceleration
        self.max_angular_speed = max_angular_speed
        self.max_angular_acceleration = max_angular_acceleration
        self.rng = np.random.default_rng(seed)
        self.clock = time.perf_counter      # the planners' time base (a benchmark may use CPU time)

    @classmethod
    def from_config(cls, name, **kwargs):
        """Planner for a modbot configuration (shipped name or YAML path)."""
        return cls(RobotDescription.from_config(name), **kwargs)

    def close(self):
        self.checker.close()

    def hold_gripper(self, servo_deg):
        """Check the fingers at this servo angle (degrees, as the gripper reports it) from now on."""
        if self.gripper is None:
            raise PlanningError("the robot has no gripper to hold")
        try:
            self.checker.set_held(self.gripper.joint_angles(servo_deg))
        except ValueError as e:
            raise PlanningError(f"gripper: {e}") from None

    # --- states and goals --------------------------------------------------------------------
    def model_for(self, link=None):
        """RobotModel base → ``link`` (default: the tip link), made once per link."""
        link = link or self.model.tip_link
        if link not in self._models:
            try:
                self._models[link] = RobotModel.from_urdf(self.urdf, self.model.base_link, link)
            except ModelError as e:
                raise PlanningError(f"link '{link}': {e}") from None
            if self._models[link].joint_names != self.joint_names:
                del self._models[link]
                raise PlanningError(f"link '{link}' is not moved by the planned joints {', '.join(self.joint_names)}")
        return self._models[link]

    def add_named_point(self, name, q):
        self.named_points[name] = self._vector(q, f"named point '{name}'")

    def _vector(self, q, what):
        try:
            return self.model.check(q, what)
        except ModelError as e:
            raise PlanningError(str(e)) from None

    def check_state(self, q, what="start"):
        """q as an array if within the limits and collision-free, else PlanningError saying why."""
        q = self._vector(q, what)
        bad = [f"{self.joint_names[i]} = {q[i]:.4f} rad not in [{self.model.lower[i]:.4f}, {self.model.upper[i]:.4f}]"
               for i in range(self.n) if not self.model.lower[i] - 1e-9 <= q[i] <= self.model.upper[i] + 1e-9]
        if bad:
            raise PlanningError(f"{what} is outside the joint limits: {'; '.join(bad)}")
        contacts = self.checker.contacts(q)
        if contacts:
            raise PlanningError(f"{what} in collision: {', '.join(str(c) for c in contacts)}")
        return q

    def contacts(self, q):
        return self.checker.contacts(self._vector(q, "q"))

    def distance(self, q):
        return self.checker.distance(self._vector(q, "q"))

    def as_goal(self, goal):
        if isinstance(goal, (JointGoal, PoseGoal, NamedGoal)):
            return goal
        if isinstance(goal, str):
            return NamedGoal(goal)
        return JointGoal(goal)

    def solve_goal(self, goal, start):
        """(joint goal, whether position-only, description) of any goal, checked for collisions."""
        goal = self.as_goal(goal)
        if isinstance(goal, JointGoal):
            return self.check_state(goal.positions, "goal"), False, "the joint goal"
        if isinstance(goal, NamedGoal):
            if goal.name not in self.named_points:
                raise PlanningError(f"no named point '{goal.name}' (known: {', '.join(sorted(self.named_points)) or 'none'})")
            return self.check_state(self.named_points[goal.name], f"goal '{goal.name}'"), False, f"'{goal.name}'"
        model = self.model_for(goal.link)
        T, mode = goal_mode(model, goal.pose, goal.mode)
        where = describe_pose(T, model.tip_link, mode == "pose")
        solutions, best = ik_solutions(model, T, mode, start, self.rng)
        if not solutions:
            raise PlanningError(f"no IK solution for the goal {where}: out of reach "
                                f"(nearest try {best * 1e3:.1f} mm off)")
        for q in solutions:
            if self.checker.is_valid(q):
                return q, mode == "position", where
        raise PlanningError(f"goal in collision: all {len(solutions)} IK solutions for {where} collide "
                            f"(the nearest: {self.checker.describe(solutions[0])})")

    # --- the scene ---------------------------------------------------------------------------
    def attach(self, name, q, link=None, touch_links=None, shape=None, pose=None):
        """Attach world object ``name`` (or a new ``shape`` at ``pose`` in the link frame) to
        ``link`` (default: the tip link) at state q. ``touch_links`` default: every link rigidly
        joined to ``link`` (for the gripper: its body and fingers)."""
        link = link or self.model.tip_link
        if name in self.checker.link_names:
            raise PlanningError(f"'{name}' is a robot link: give the object another name")
        if touch_links is None:
            touch_links = sorted(self.description.rigid_group(link, self.joint_names))
        q = self._vector(q, "q")
        return self.scene.attach(name, link, self.checker.link_pose(q, link), touch_links, shape, pose)

    def detach(self, name, q):
        """Put attached object ``name`` back into the world where it is at state q."""
        if name not in self.scene.attached:
            return self.scene.detach(name, np.eye(4))        # raises, naming the attached objects
        obj = self.scene.attached[name]
        return self.scene.detach(name, self.checker.link_pose(self._vector(q, "q"), obj.link))

    # --- motions -----------------------------------------------------------------------------
    def plan(self, start, goal, planner=DEFAULT_PLANNER, time_budget=5.0, velocity_scaling=1.0,
             acceleration_scaling=1.0):
        """A collision-free trajectory start → goal planned with OMPL (RRTConnect by default)."""
        t0, checks0 = self.clock(), self.checker.checks
        check_scaling(velocity_scaling, acceleration_scaling)
        check_time_budget(time_budget)
        planner = resolve_planner(planner)
        q0 = self.check_state(start, "start")
        q1, position_only, where = self.solve_goal(goal, q0)
        if np.allclose(q0, q1, atol=1e-9):
            return MotionPlan("plan", _single_point(self.joint_names, q1), [q0, q1], "already at the goal", "solved",
                              planner, position_only=position_only, checks=self.checker.checks - checks0)
        plan = self._planned(q0, q1, planner, time_budget, velocity_scaling, acceleration_scaling, "plan")
        plan.position_only = position_only
        plan.planning_time = self.clock() - t0
        plan.checks = self.checker.checks - checks0
        plan.message = (f"{planner} to {where}: {plan.stop} after {plan.planning_time:.2f} s, "
                        f"{len(plan.waypoints)} waypoints, {plan.path_length:.2f} rad, "
                        f"{plan.trajectory.duration:.2f} s" + (" (position only)" if position_only else ""))
        return plan

    def ptp(self, start, goal, velocity_scaling=1.0, acceleration_scaling=1.0, planner=DEFAULT_PLANNER,
            time_budget=5.0):
        """Synchronised joint-space motion to a joint, named or Cartesian goal (Pilz PTP)."""
        t0, checks0 = self.clock(), self.checker.checks
        check_scaling(velocity_scaling, acceleration_scaling)
        check_time_budget(time_budget)
        q0 = self.check_state(start, "start")
        q1, position_only, where = self.solve_goal(goal, q0)
        hit = self.checker.check_motion(q0, q1)
        if hit is None:
            traj, _ = parameterize_polyline([q0, q1], self.joint_names, self.velocity_limits * velocity_scaling,
                                            self.acceleration_limits * acceleration_scaling, [0.0, 0.0])
            plan = MotionPlan("ptp", traj, [q0, q1], f"PTP to {where}: straight joint-space line, {traj.duration:.2f} s",
                              "straight", path_length=float(np.linalg.norm(q1 - q0)))
        else:
            planner = resolve_planner(planner)
            plan = self._planned(q0, q1, planner, time_budget, velocity_scaling, acceleration_scaling, "ptp")
            plan.planned_around = True
            plan.message = (f"PTP to {where}: the straight joint-space line collides ({hit.pairs()} at "
                            f"{hit.fraction:.0%} of it); planned around with {planner} ({plan.stop}), "
                            f"{plan.trajectory.duration:.2f} s")
        plan.position_only = position_only
        plan.planning_time = self.clock() - t0
        plan.checks = self.checker.checks - checks0
        return plan

    def lin(self, start, goal, speed=0.1, link=None, acceleration_scaling=1.0, allow_partial=False):
        """Straight Cartesian line of ``link`` to ``goal`` (a pose, PoseGoal, or a joint / named
        goal whose pose is taken) at ``speed`` m/s (≤ max_cartesian_speed)."""
        t0, checks0 = time.perf_counter(), self.checker.checks
        slowest = MIN_SCALING * self.max_cartesian_speed
        if not (isinstance(speed, (int, float)) and slowest <= speed <= self.max_cartesian_speed):
            raise PlanningError(f"LIN speed must be in [{slowest:g}, {self.max_cartesian_speed:g}] m/s "
                                f"(1 to 100 % of max_cartesian_speed), got {speed!r}")
        check_scaling(1.0, acceleration_scaling)
        q0 = self.check_state(start, "start")
        goal = NamedGoal(goal) if isinstance(goal, str) else goal
        goal = goal if isinstance(goal, (PoseGoal, JointGoal, NamedGoal)) else PoseGoal(goal)
        if isinstance(goal, PoseGoal):
            model = self.model_for(goal.link or link)
            T1, mode = goal_mode(model, goal.pose, goal.mode)
        else:
            model = self.model_for(link)
            q_goal, _, _ = self.solve_goal(goal, q0)
            T1, mode = model.fk(q_goal), "pose" if model.n >= 6 else "position"
        position_only = mode == "position"
        T0 = model.fk(q0)
        if position_only:
            T1 = T1.copy()
            T1[:3, :3] = T0[:3, :3]
        line = CartesianLine(T0, T1)
        if line.length < 1e-6 and line.angle < 1e-6:
            raise PlanningError(f"LIN goal equals the start pose ({describe_pose(T0, model.tip_link, not position_only)})")
        path = follow_line(model, self.checker, q0, line, position_only, rng=self.rng)
        if len(path.q) >= 2:
            cap_v, cap_a = [], []
            if line.length > 1e-9:
                cap_v.append(speed / line.length)
                cap_a.append(self.max_cartesian_acceleration * acceleration_scaling / line.length)
            if not position_only and line.angle > 1e-9:
                cap_v.append(self.max_angular_speed / line.angle)
                cap_a.append(self.max_angular_acceleration * acceleration_scaling / line.angle)
            traj = time_parameterize_samples(path.sigma, path.q, self.joint_names, self.velocity_limits,
                                             self.acceleration_limits, 1.0, acceleration_scaling,
                                             min(cap_v), min(cap_a))
        else:
            traj = _single_point(self.joint_names, q0)
        note = f" (position-only: {self.n} joints cannot hold an orientation)" if position_only and self.n < 6 else ""
        if path.reason == "complete":
            message = f"LIN to {describe_pose(T1, model.tip_link, not position_only)}: complete, {traj.duration:.2f} s{note}"
        else:
            message = stop_message(path, model.tip_link, position_only) + note
        plan = MotionPlan("lin", traj, path.q, message, path.reason, fraction=path.fraction, position_only=position_only,
                          path_length=line.length, planning_time=time.perf_counter() - t0,
                          checks=self.checker.checks - checks0)
        if not plan.complete and not allow_partial:
            raise PlanningError(message, plan)
        return plan

    # --- internals ---------------------------------------------------------------------------
    def _planned(self, q0, q1, planner, time_budget, velocity_scaling, acceleration_scaling, kind):
        """Plan, time and certify; repair what certification finds (see the module docstring). A
        path the local repairs cannot fix is planned afresh once (the planners are randomized)."""
        try:
            return self._planned_once(q0, q1, planner, time_budget, velocity_scaling, acceleration_scaling, kind)
        except _Unrepaired:
            return self._planned_once(q0, q1, planner, time_budget, velocity_scaling, acceleration_scaling, kind)

    def _planned_once(self, q0, q1, planner, time_budget, velocity_scaling, acceleration_scaling, kind):
        vmax = self.velocity_limits * velocity_scaling
        amax = self.acceleration_limits * acceleration_scaling
        pp = plan_path(self.checker.is_valid, q0, q1, self.model.lower, self.model.upper, planner,
                       time_budget, self.resolution, clock=self.clock, motion_valid=self._motion_valid)
        waypoints = distinct(pp.waypoints)
        tolerances = [self.path_tolerance] * len(waypoints)
        repairs = 0
        while True:
            traj, where = parameterize_polyline(waypoints, self.joint_names, vmax, amax, tolerances)
            hit = self.certify(traj)
            if hit is None:
                break
            k, collision = hit
            on_blend, j = where[k]
            if on_blend:                       # narrow the blend, at last pass the corner at rest
                tolerances[j] = tolerances[j] / 4 if tolerances[j] > self.path_tolerance / 10 else 0.0
                continue
            repairs += 1
            if repairs > REPAIRS:
                raise _Unrepaired(f"the planned path collides between the states {planner} checked "
                                    f"({collision.pairs()}) and {REPAIRS} local re-plans did not fix it")
            try:
                local = plan_path(self.checker.is_valid, waypoints[j], waypoints[j + 1], self.model.lower,
                                  self.model.upper, "RRTConnect", min(time_budget, REPAIR_BUDGET),
                                  self.certified_resolution(), clock=self.clock,
                                  motion_valid=self.checker.motion_valid, attempts=1)
            except PlanningError as e:         # e.g. a waypoint closer to an obstacle than motion_valid's margin
                raise _Unrepaired(f"the planned path collides between the states {planner} checked "
                                  f"({collision.pairs()}) and a local re-plan failed: {e}") from None
            inner = local.waypoints[1:-1]
            waypoints = distinct(waypoints[:j + 1] + inner + waypoints[j + 1:])
            tolerances = tolerances[:j + 1] + [self.path_tolerance] * (len(waypoints) - len(tolerances)) \
                + tolerances[j + 1:]
        return MotionPlan(kind, traj, waypoints, "", pp.stop, planner,
                          time_to_first_solution=pp.time_to_first_solution, first_length=pp.first_length,
                          planned_length=pp.planned_length, path_length=path_length(waypoints),
                          resolution=self.resolution, repairs=repairs)

    def _motion_valid(self, q_a, q_b):
        return self.checker.motion_valid(q_a, q_b, PLAN_STEP)

    def certified_resolution(self):
        """The longest valid segment fraction at which OMPL's own checks are as fine as ``certify``:
        a joint step of length ℓ moves no robot point more than ‖r‖ℓ (Cauchy-Schwarz on Σ rᵢ|Δqᵢ|)."""
        extent = float(np.linalg.norm(self.model.upper - self.model.lower))
        return self.checker.max_step / (float(np.linalg.norm(self.checker.radii)) * extent)

    def check_trajectory(self, trajectory, start=None):
        """A supplied `JointTrajectory` in the planner's joint order, if it keeps every limit and
        certifies against the current scene; else PlanningError saying what, where and when.
        ``start``: the arm's state; a trajectory whose first point comes later than 0 s begins
        there at rest (the controller moves from where the arm is), so one point is a whole motion."""
        names, pts = list(trajectory.joint_names), trajectory.points
        if sorted(names) != sorted(self.joint_names):
            raise PlanningError(f"the trajectory's joint_names must be the arm's joints {', '.join(self.joint_names)} "
                                f"(in any order), got {names}")
        if not pts:
            raise PlanningError("the trajectory has no points")
        if len(pts) > MAX_GRID + 1:
            raise PlanningError(f"the trajectory has {len(pts)} points, more than {MAX_GRID + 1}")
        order = [names.index(j) for j in self.joint_names]
        t = np.array([p.time_from_start for p in pts], float)
        if not (np.all(np.isfinite(t)) and t[0] >= 0 and np.all(np.diff(t) > 0)):
            raise PlanningError(f"the trajectory's time_from_start must be finite, from 0 on and increasing, "
                                f"got {list(t)}")
        rows = []
        for what, values in (("positions", [p.positions for p in pts]), ("velocities", [p.velocities for p in pts])):
            for k, v in enumerate(values):
                if len(v) != self.n or not np.all(np.isfinite(np.asarray(v, float))):
                    raise PlanningError(f"point {k} of the trajectory: {what} must be {self.n} finite numbers, "
                                        f"got {list(v)}")
            rows.append(np.array(values, float)[:, order])
        q, qd = rows
        if start is not None and t[0] > 0:
            t, q, qd = np.concatenate([[0.0], t]), np.vstack([start, q]), np.vstack([np.zeros(self.n), qd])
        traj = JointTrajectory(list(self.joint_names), [TrajectoryPoint(float(t[k]), q[k], qd[k], np.zeros(self.n))
                                                         for k in range(len(t))])
        self.check_state(q[0], "the trajectory's first point")
        if len(t) > 1:
            lo, hi = cubic_position_bounds(t, q, qd)
            v_ext, a_ext, _, _ = cubic_extremes(t, q, qd)
            T, h = np.diff(t)[:, None], np.abs(np.diff(q, axis=0))    # first-order effect of a change of T
            v_end = np.maximum(np.abs(qd[:-1]), np.abs(qd[1:]))          # by TIME_RESOLUTION on the extremes
            vmax, amax = self.velocity_limits, self.acceleration_limits
            v_slack = np.minimum(6 * h / T ** 2 * TIME_RESOLUTION, ROUNDING_TOLERANCE * vmax)
            a_slack = np.minimum((12 * h / T ** 3 + 6 * v_end / T ** 2) * TIME_RESOLUTION, ROUNDING_TOLERANCE * amax)
            for what, bad in (("position", (lo < self.model.lower - 1e-9) | (hi > self.model.upper + 1e-9)),
                              ("velocity", v_ext > vmax * (1 + LIMIT_TOLERANCE) + v_slack),
                              ("acceleration", a_ext > amax * (1 + LIMIT_TOLERANCE) + a_slack)):
                if bad.any():
                    k, i = np.argwhere(bad)[0]
                    raise PlanningError(f"the trajectory leaves the {what} limits of {self.joint_names[i]} "
                                        f"between t = {t[k]:.3f} s and {t[k + 1]:.3f} s")
        hit = self.certify(traj)
        if hit is not None:
            _, collision = hit
            raise PlanningError(f"the trajectory collides at t = {collision.fraction * traj.duration:.3f} s: "
                                f"{collision.pairs()}")
        return traj

    def certify(self, trajectory, max_step=None, checker=None):
        """The first collision of the motion the controller executes (the cubics between the
        points, sampled ≤ ``max_step`` of robot motion apart): (interval, MotionCollision) or None.
        Exact: the samples go through ``first_invalid``, where a state the conservative box bounds
        call free is provably free and pybullet decides every state they leave open.
        ``checker``: another CollisionChecker of this robot (e.g. without padding), default ours."""
        checker = checker or self.checker
        pts = trajectory.points
        if len(pts) < 2:
            return None
        t, q, qd = trajectory.times(), trajectory.positions(), trajectory.velocities()
        v_ext, _, _, _ = cubic_extremes(t, q, qd)
        step = max_step or checker.max_step
        radii = checker.radii
        T = np.diff(t)
        if not checker.is_valid(q[0]):
            return 0, MotionCollision(0.0, q[0], tuple(checker.contacts(q[0])))
        samples, where = [], []                  # every interval's states, checked in one batch
        for k in range(len(T)):
            m = max(1, int(math.ceil(float(radii @ v_ext[k]) * T[k] / step)))
            tau = (np.arange(1, m + 1) / m * T[k])[:, None]
            _, _, c2, c3 = cubic(q[k], q[k + 1], qd[k], qd[k + 1], T[k])     # the controller's cubic
            samples.append(q[k] + qd[k] * tau + c2 * tau ** 2 + c3 * tau ** 3)
            where += [(k, t[k] + tau[j, 0]) for j in range(m)]
        bad = checker.first_invalid(np.concatenate(samples))
        if bad is None:
            return None
        k, at = where[bad]
        x = np.concatenate(samples)[bad]
        return k, MotionCollision(float(at / t[-1]), x, tuple(checker.contacts(x)))
