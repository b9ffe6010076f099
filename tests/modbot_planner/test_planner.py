"""Planning, PTP and LIN as a user sees them: collision-free, at the goal, and failures that say why."""
import math

import numpy as np
import pytest

from modbot_description import build_urdf, load_config
from modbot_planner.collision import CollisionChecker
from modbot_planner.errors import PlanningError
from modbot_planner.goals import JointGoal, NamedGoal, PoseGoal
from modbot_kdl.transforms import rotvec_matrix as rotation
from modbot_planner.planner import Planner
from modbot_planner.scene import Box
from modbot_planner.timing import (JointTrajectory, TrajectoryPoint, cubic_extremes, parameterize_polyline,
                                   time_parameterize)

# thesis_3dof: a box between the two sides the arm moves between, on a table
BOX = ((0.06, 0.16, 0.3), (0.22, 0.0, 0.4))
LEFT, RIGHT = np.array([0.9, -0.5, 0.9]), np.array([-0.9, -0.5, 0.9])
BUDGET = 5.0          # s: generous (the machine is shared); the tests are about answers, not speed


def blocked(planner):
    planner.scene.add_plane("table")
    planner.scene.add_box("box", *BOX)
    return planner


def executed_states(traj, joint_step):
    """The controller's motion (cubics between the points), sampled ≤ joint_step apart (rad)."""
    t = traj.times()
    peak, _, _, _ = cubic_extremes(t, traj.positions(), traj.velocities())     # exact, per interval
    states = [traj.points[0].positions]
    for k, (a, b) in enumerate(zip(t, t[1:])):
        m = max(1, int(math.ceil(np.linalg.norm(peak[k]) * (b - a) / joint_step)))
        states += [traj.sample(a + (b - a) * j / m)[0] for j in range(1, m + 1)]
    return states


def test_every_planned_path_is_collision_free_at_a_finer_resolution(p3):
    coarse = Planner(p3.urdf, acm=p3.acm, resolution=0.05, padding=0.0, seed=3)   # 1 rad between checks
    try:
        blocked(coarse)
        truth = CollisionChecker(p3.urdf, p3.joint_names, p3.acm, coarse.scene, padding=0.0)
        assert truth.check_motion(LEFT, RIGHT) is not None            # the straight line hits the box
        extent = float(np.linalg.norm(coarse.model.upper - coarse.model.lower))
        fine = 0.05 * extent / 100                                      # 100x finer than the planner's
        for planner in ("RRTConnect", "RRTstar"):
            plan = coarse.plan(LEFT, JointGoal(RIGHT), planner=planner, time_budget=BUDGET)
            states = executed_states(plan.trajectory, fine)
            bad = [truth.describe(q) for q in states if not truth.is_valid(q)]
            assert not bad, f"{planner}: {bad[:3]}"
            assert np.abs(states[-1] - RIGHT).max() < 1e-4
        truth.close()
    finally:
        coarse.close()


def test_motion_checks_leave_certification_nothing_to_find_on_a_grazing_line(p3):
    """Issue 19's refusal: a joint-1 sweep lowered onto the box until its states just come inside
    the padding (seeded). The planner's motion check (states 5 mm apart) passed lines whose timed
    trajectory certification then flagged — its states lie between the planner's; now a line it
    passes certifies (it keeps the padding + 2.5 mm at its states), and the same line 4 mm
    clear of the padding still passes."""
    p3.scene.add_box("box", (0.08, 0.3, 0.2), (0.22, 0.0, 0.45))
    checker = p3.checker
    rng = np.random.default_rng(2)
    a = np.array([-1.2, *rng.uniform(-0.8, 0.8, 2)])
    b = np.array([1.2, *a[1:]]) + np.r_[0.0, rng.normal(0, 0.1, 2)]
    up = np.array([0.0, 1.0, 0.0])

    def clear(s):              # the continuum of the shifted line, 0.2 mm apart, keeps the padding
        return checker.check_motion(a + s * up, b + s * up, max_step=0.0002, include_start=True) is None

    free, hit = -1.1, -1.0
    assert clear(free) and not clear(hit)
    for _ in range(30):
        mid = 0.5 * (free + hit)
        free, hit = (mid, hit) if clear(mid) else (free, mid)
    for depth in np.logspace(-7, -5.5, 10):                        # rad beyond the boundary: inside the padding
        s = hit + depth * np.sign(hit - free)
        q_a, q_b = a + s * up, b + s * up
        traj, _ = parameterize_polyline([q_a, q_b], p3.joint_names, p3.velocity_limits, p3.acceleration_limits, [0.0, 0.0])
        if p3._motion_valid(q_a, q_b):
            assert p3.certify(traj) is None, depth
    clear_by = free + 0.03 * np.sign(free - hit)                    # 4 mm clear of the padding
    assert p3._motion_valid(a + clear_by * up, b + clear_by * up)


@pytest.mark.parametrize("planner", ["RRTstar", "RRTConnect"])
def test_plan_goes_around_the_box_to_the_joint_goal(p3, planner):
    blocked(p3)
    plan = p3.plan(LEFT, JointGoal(RIGHT), planner=planner, time_budget=BUDGET)
    assert plan.stop == ("solved" if planner == "RRTConnect" else "converged")
    assert np.abs(plan.trajectory.points[-1].positions - RIGHT).max() < 1e-4
    assert len(plan.waypoints) > 2 and plan.path_length > np.linalg.norm(RIGHT - LEFT)
    assert all(p3.checker.is_valid(q) for q in plan.waypoints)
    assert plan.message.startswith(f"{planner} to the joint goal: {plan.stop}")
    t = plan.trajectory.times()
    assert np.all(np.diff(t) > 0)


def test_pose_and_named_goals(p3):
    p3.add_named_point("ready", [0.4, -0.9, 1.4])
    plan = p3.plan(np.zeros(3), NamedGoal("ready"), time_budget=BUDGET)
    assert np.abs(plan.trajectory.points[-1].positions - [0.4, -0.9, 1.4]).max() < 1e-4
    target = np.array([0.18, 0.12, 0.52])
    plan = p3.plan(np.zeros(3), PoseGoal(target), planner="RRTConnect", time_budget=BUDGET)
    reached = p3.model.fk(plan.trajectory.points[-1].positions)[:3, 3]
    assert np.linalg.norm(reached - target) < 1e-4 and plan.position_only


def test_a_local_re_plan_that_finds_nothing_leads_to_a_fresh_plan_not_a_refusal(p3, monkeypatch):
    """Certification flags a straight part once, and its local re-plan (RRTConnect between the two
    waypoints) fails, as it can from a waypoint nearer an obstacle than motion_valid's margin: the
    path is planned afresh (a CI run saw this PTP refused with the local planner's own error)."""
    import modbot_planner.planner as planner_module
    blocked(p3)
    wheres, calls = [], []
    real_parameterize, real_plan_path, real_certify = (planner_module.parameterize_polyline,
                                                       planner_module.plan_path, Planner.certify)

    def parameterize(*args, **kwargs):
        traj, where = real_parameterize(*args, **kwargs)
        wheres.append(where)
        return traj, where

    def plan_path(*args, **kwargs):
        calls.append("local" if kwargs.get("attempts") == 1 else "global")
        if calls[-1] == "local":
            raise PlanningError("time budget exceeded: RRTConnect found no path in 2 s")
        return real_plan_path(*args, **kwargs)

    class Flagged:
        def pairs(self):
            return "module3_coupling – box"

    def certify(self, trajectory, *args, **kwargs):
        if calls.count("global") == 1:              # the first plan: its first straight part collides
            return next(k for k, (on_blend, _) in enumerate(wheres[-1]) if not on_blend), Flagged()
        return real_certify(self, trajectory, *args, **kwargs)

    monkeypatch.setattr(planner_module, "parameterize_polyline", parameterize)
    monkeypatch.setattr(planner_module, "plan_path", plan_path)
    monkeypatch.setattr(Planner, "certify", certify)
    plan = p3.plan(LEFT, JointGoal(RIGHT), time_budget=BUDGET)
    assert calls == ["global", "local", "global"]
    assert np.abs(plan.trajectory.points[-1].positions - RIGHT).max() < 1e-4


def test_ptp_is_a_synchronised_straight_line_when_free(p3):
    goal = np.array([1.0, -0.3, 0.6])
    plan = p3.ptp(np.zeros(3), JointGoal(goal), velocity_scaling=0.5)
    assert plan.stop == "straight" and not plan.planned_around
    for p in plan.trajectory.points:
        f = p.positions / goal
        assert np.ptp(f) < 1e-9                               # all joints at the same fraction
    assert np.abs(plan.trajectory.points[-1].positions - goal).max() < 1e-4
    peak = np.max(np.abs(plan.trajectory.velocities()), axis=0)
    assert np.all(peak <= 0.5 * p3.velocity_limits + 1e-9)
    slow = p3.ptp(np.zeros(3), JointGoal(goal), velocity_scaling=0.5, acceleration_scaling=0.25)
    assert slow.trajectory.duration > plan.trajectory.duration


def test_ptp_plans_around_a_colliding_line_and_says_so(p3):
    blocked(p3)
    plan = p3.ptp(LEFT, JointGoal(RIGHT), time_budget=BUDGET)
    assert plan.planned_around and "the straight joint-space line collides" in plan.message
    assert "box" in plan.message and "planned around with RRTConnect" in plan.message
    assert np.abs(plan.trajectory.points[-1].positions - RIGHT).max() < 1e-4


def test_ptp_to_a_cartesian_goal(p6):
    q_goal = np.array([0.3, -0.6, 0.9, 0.2, -0.8, 0.4])
    target = p6.model.fk(q_goal)
    plan = p6.ptp(np.zeros(6), PoseGoal(target), time_budget=BUDGET)
    reached = p6.model.fk(plan.trajectory.points[-1].positions)
    assert np.linalg.norm(reached[:3, 3] - target[:3, 3]) < 1e-4
    assert np.linalg.norm(reached[:3, :3] - target[:3, :3]) < 1e-4


def on_line(model, traj, p0, p1):
    """Largest distance (m) of the executed tool path from the segment p0-p1, and the peak speed (m/s)."""
    d = p1 - p0
    worst, speed, prev = 0.0, 0.0, None
    for t in np.arange(0.0, traj.duration, 0.002):
        p = model.fk(traj.sample(t)[0])[:3, 3]
        s = np.clip(np.dot(p - p0, d) / np.dot(d, d), 0.0, 1.0)
        worst = max(worst, float(np.linalg.norm(p - (p0 + s * d))))
        if prev is not None:
            speed = max(speed, float(np.linalg.norm(p - prev)) / 0.002)
        prev = p
    return worst, speed


def test_lin_follows_the_line_to_the_goal_position_only_on_3_joints(p3):
    q0 = np.array([0.2, -0.8, 1.2])
    p0 = p3.model.fk(q0)[:3, 3]
    goal = p0 + np.array([0.08, -0.12, -0.1])
    plan = p3.lin(q0, goal, speed=0.05)
    assert plan.complete and plan.stop == "complete" and plan.position_only
    assert "position-only" in plan.message
    end = p3.model.fk(plan.trajectory.points[-1].positions)[:3, 3]
    assert np.linalg.norm(end - goal) < 1e-4
    off, speed = on_line(p3.model, plan.trajectory, p0, goal)
    assert off < 1e-3 and speed <= 0.05 * 1.02


def test_lin_slerps_the_orientation_on_6_joints(p6):
    q0 = np.array([0.2, -1.42, -0.78, 1.42, -1.26, -1.07])
    T0 = p6.model.fk(q0)
    T1 = T0.copy()
    T1[:3, 3] += [0.05, 0.1, -0.05]
    T1[:3, :3] = T0[:3, :3] @ rotation(np.array([0.0, 0.3, 0.0]))     # 0.3 rad about the tool's y
    plan = p6.lin(q0, T1, speed=0.1)
    assert plan.complete and not plan.position_only
    end = p6.model.fk(plan.trajectory.points[-1].positions)
    assert np.linalg.norm(end[:3, 3] - T1[:3, 3]) < 1e-4 and np.linalg.norm(end[:3, :3] - T1[:3, :3]) < 1e-4
    for f in (0.25, 0.5, 0.75):                  # orientation and position advance together (slerp)
        q = plan.trajectory.sample(f * plan.trajectory.duration)[0]
        T = p6.model.fk(q)
        s = np.dot(T[:3, 3] - T0[:3, 3], T1[:3, 3] - T0[:3, 3]) / np.sum((T1[:3, 3] - T0[:3, 3]) ** 2)
        assert np.linalg.norm(T[:3, :3] - T0[:3, :3] @ rotation(np.array([0.0, 0.3 * s, 0.0]))) < 2e-3
    off, _ = on_line(p6.model, plan.trajectory, T0[:3, 3], T1[:3, 3])
    assert off < 1e-3


# --- failures: each kind, with its message ----------------------------------------------------

def test_no_ik_for_the_goal(p3):
    with pytest.raises(PlanningError, match=r"no IK solution for the goal tool0 at \(1\.000, 0\.000, 0\.400\) m: "
                                            r"out of reach"):
        p3.plan(np.zeros(3), PoseGoal((1.0, 0.0, 0.4)))


def test_goal_in_collision_names_the_pair(p3):
    blocked(p3)
    inside = np.array([0.0, -0.3, 0.6])
    assert "box" in p3.checker.describe(inside)
    with pytest.raises(PlanningError, match="goal in collision: .*– box"):
        p3.plan(LEFT, JointGoal(inside))
    with pytest.raises(PlanningError, match=r"goal in collision: all \d+ IK solutions for tool0 at .* collide"):
        p3.ptp(LEFT, PoseGoal(BOX[1]))


def test_start_in_collision_names_the_pair(p3):
    blocked(p3)
    with pytest.raises(PlanningError, match=r"start in collision: \w+ – box \("):
        p3.plan(np.array([0.0, -0.3, 0.6]), JointGoal(LEFT))
    with pytest.raises(PlanningError, match="start is outside the joint limits: joint2 = 7.0000 rad"):
        p3.plan([0.0, 7.0, 0.0], JointGoal(LEFT))


def test_time_budget_exceeded(p3):
    # joint 3 cannot fold through ±π (module 2 and 3 housings collide): q3 = 5 is out of reach from 0
    with pytest.raises(PlanningError, match=r"time budget exceeded: RRTConnect found no path in 0.3 s"):
        p3.plan(np.zeros(3), JointGoal([0.0, 0.0, 5.0]), planner="RRTConnect", time_budget=0.3)


def test_planner_names(p3):
    with pytest.raises(PlanningError, match="unknown planner 'RRTfoo'; known planners: RRTstar, "):
        p3.plan(np.zeros(3), JointGoal(LEFT), planner="RRTfoo")
    with pytest.raises(PlanningError, match="planner 'PRM' is not available"):
        p3.plan(np.zeros(3), JointGoal(LEFT), planner="PRM")
    with pytest.raises(PlanningError, match="no named point 'home'"):
        p3.plan(np.zeros(3), "home")


def test_lin_stops_at_a_collision(p3):
    q0 = np.array([0.0, -0.8, 1.2])
    p0 = p3.model.fk(q0)[:3, 3]
    p3.scene.add_box("post", (0.04, 0.04, 0.04), p0 + [0.0, 0.1, 0.0])
    with pytest.raises(PlanningError, match=r"LIN stopped at fraction 0\.\d+ because of a collision "
                                            r"[\w_]+ – post.* at tool0 at \(") as e:
        p3.lin(q0, p0 + [0.0, 0.2, 0.0])
    partial = e.value.plan
    assert partial.stop == "collision" and 0 < partial.fraction < 0.5
    assert p3.checker.is_valid(partial.trajectory.points[-1].positions)
    again = p3.lin(q0, p0 + [0.0, 0.2, 0.0], allow_partial=True)
    assert again.fraction == partial.fraction


def test_lin_stops_at_a_singularity(p3):
    q0 = np.array([0.0, -0.68167, 1.97276])                  # tool0 at (0.1, 0, 0.55)
    with pytest.raises(PlanningError, match=r"LIN stopped at fraction 0\.4\d+ because of a singularity .* "
                                            r"at tool0 at \(-?0\.00\d, -?0\.000, 0\.550\) m"):
        p3.lin(q0, (-0.1, 0.0, 0.55))                        # across joint 1's axis


def test_lin_stops_at_a_joint_jump():
    urdf = build_urdf(load_config("thesis_3dof"))
    i = urdf.index('<joint name="joint3"')
    urdf = urdf[:i] + urdf[i:].replace('lower="-6.283185307179586"', 'lower="0.9"', 1)   # elbow stops at 0.9 rad
    planner = Planner(urdf, acm_samples=300)
    try:
        q0 = np.array([0.0, -0.8, 1.6])
        goal = planner.model.fk([0.0, -0.5, 0.5])[:3, 3]     # stretching: the elbow would pass 0.9 rad
        with pytest.raises(PlanningError, match=r"LIN stopped at fraction 0\.8\d+ because of a joint jump "
                                                r"\(\d\.\d\d rad to the next solution, .*\) at tool0 at \("):
            planner.lin(q0, goal)
    finally:
        planner.close()


def test_lin_stops_where_the_line_leaves_the_workspace(p3):
    with pytest.raises(PlanningError, match=r"because of a singularity .* at tool0 at \(0\.3\d\d, "):
        p3.lin(np.array([0.0, -0.3, 0.6]), (0.6, 0.0, 0.45))        # the stretched arm is singular
    q0 = np.zeros(3)
    with pytest.raises(PlanningError, match=r"LIN speed must be in \[0.0025, 0.25\] m/s"):
        p3.lin(q0, (0.3, 0.0, 0.4), speed=0.5)
    with pytest.raises(PlanningError, match="LIN goal equals the start pose"):
        p3.lin(q0, p3.model.fk(q0)[:3, 3])


def test_lin_stops_at_a_joint_limit():
    urdf = build_urdf(load_config("thesis_3dof"))
    i = urdf.index('<joint name="joint1"')
    urdf = urdf[:i] + urdf[i:].replace('lower="-6.283185307179586" upper="6.283185307179586"',
                                       'lower="-3.5" upper="0.5"', 1)
    planner = Planner(urdf, acm_samples=300)
    try:
        q0 = np.array([0.2, -0.8, 1.2])
        p = planner.model.fk(q0)[:3, 3]
        goal = (math.cos(1.0) * p[0] - math.sin(1.0) * p[1], math.sin(1.0) * p[0] + math.cos(1.0) * p[1], p[2])
        with pytest.raises(PlanningError, match=r"LIN stopped at fraction 0\.\d+ because of no IK solution next "
                                                r"to the previous step \(out of reach, or a joint limit\)"):
            planner.lin(q0, goal)                                      # joint 1 stops at 0.5 rad
    finally:
        planner.close()


def test_planning_with_an_attached_object(p3):
    q_grasp = np.array([0.9, -0.5, 0.9])
    blocked(p3)
    p3.attach("bar", q_grasp, link="tcp", shape=Box((0.02, 0.02, 0.12)), pose=(0.0, 0.0, 0.03))
    plan = p3.plan(q_grasp, JointGoal(RIGHT), planner="RRTConnect", time_budget=BUDGET)
    assert all(p3.checker.is_valid(q) for q in executed_states(plan.trajectory, 0.01))
    p3.detach("bar", plan.trajectory.points[-1].positions)
    assert "bar" in p3.scene.names()


# --- ranges and refusals (issue 16) -------------------------------------------------------------
@pytest.mark.parametrize("budget", [0.0, -1.0, math.nan, 61.0, 1e9])
def test_a_time_budget_outside_its_range_is_refused(p3, budget):
    for call in (p3.plan, p3.ptp):
        with pytest.raises(PlanningError, match=r"time_budget must be in \(0, 60\] s"):
            call(np.zeros(3), JointGoal([0.5, 0.0, 0.0]), time_budget=budget)


def test_a_lin_to_a_goal_far_out_of_reach_is_refused_before_any_ik(p3):
    for far in (1e300, 6.0):
        with pytest.raises(PlanningError, match=r"more than 1000 steps of 5 mm"):
            p3.lin(np.array([0.0, -0.3, 0.6]), (far, 0.0, 0.45))
    with pytest.raises(PlanningError, match=r"LIN speed must be in \[0.0025, 0.25\] m/s"):
        p3.lin(np.array([0.0, -0.3, 0.6]), (0.3, 0.0, 0.45), speed=1e-12)


@pytest.mark.parametrize("size, at, reason", [
    ((1e300, 1.0, 1.0), (0.0, 0.0, 0.0), "box size x must be a positive number of metres, at most 100"),
    ((0.1, 0.1, 0.1), (1e300, 0.0, 0.0), "1e\\+300 m from the origin, more than 100 m"),
    ((0.1, math.inf, 0.1), (0.0, 0.0, 0.0), "box size y must be a positive number")])
def test_an_absurd_object_is_refused(p3, size, at, reason):
    with pytest.raises(PlanningError, match=reason):
        p3.scene.add_box("b", size, at)
    assert p3.scene.names() == []


def _traj(names, times, positions, velocities=None):
    z = [np.zeros(len(names))] * len(times)
    return JointTrajectory(list(names), [TrajectoryPoint(t, np.array(q, float), np.array(v, float), np.zeros(len(q)))
                                         for t, q, v in zip(times, positions, velocities or z)])


def test_a_supplied_trajectory_in_another_joint_order_is_reordered(p3):
    planned = time_parameterize([np.zeros(3), np.array([0.3, -0.2, 0.4])], p3.joint_names, p3.velocity_limits,
                                p3.acceleration_limits)
    names = ["joint3", "joint1", "joint2"]
    order = [2, 0, 1]
    checked = p3.check_trajectory(_traj(names, planned.times(), planned.positions()[:, order],
                                        list(planned.velocities()[:, order])))
    assert checked.joint_names == p3.joint_names
    assert np.allclose(checked.positions(), planned.positions())
    assert np.allclose(checked.velocities(), planned.velocities())


def test_a_supplied_trajectory_through_an_object_is_refused_with_the_pair_and_time(p3):
    blocked(p3)
    straight = time_parameterize([LEFT, RIGHT], p3.joint_names, p3.velocity_limits, p3.acceleration_limits)
    hit = p3.certify(straight)
    assert hit is not None                                  # the planner's own checker says it hits the box
    with pytest.raises(PlanningError, match=r"the trajectory collides at t = \d+\.\d{3} s: .*box") as e:
        p3.check_trajectory(straight)
    t = float(str(e.value).split("t = ")[1].split(" s")[0])
    assert t == pytest.approx(hit[1].fraction * straight.duration, abs=1e-3)


@pytest.mark.parametrize("what, names, times, positions, reason", [
    ("a joint missing", ["joint1", "joint2"], [0.0, 1.0], [[0, 0], [0.1, 0]], "joint_names must be the arm's joints"),
    ("no points", ["joint1", "joint2", "joint3"], [], [], "has no points"),
    ("time going back", ["joint1", "joint2", "joint3"], [0.0, 1.0, 0.5], [[0, 0, 0]] * 3, "time_from_start must be"),
    ("a NaN", ["joint1", "joint2", "joint3"], [0.0, 1.0], [[0, 0, 0], [0, math.nan, 0]], "point 1 of the trajectory"),
    ("too fast", ["joint1", "joint2", "joint3"], [0.0, 0.01], [[0, 0, 0], [1.0, 0, 0]],
     "leaves the velocity limits of joint1 between t = 0.000 s and 0.010 s"),
    ("a jump in a nanosecond", ["joint1", "joint2", "joint3"], [0.0, 1.0, 1.0 + 1e-9],
     [[0, 0, 0], [0.1, 0, 0], [0.2, 0, 0]], "leaves the velocity limits of joint1 between t = 1.000 s and 1.000 s"),
    ("beyond a limit", ["joint1", "joint2", "joint3"], [0.0, 10.0], [[0, 0, 0], [0, 0, 0]],
     "leaves the position limits of joint1"),
])
def test_a_supplied_trajectory_that_breaks_a_rule_is_refused(p3, what, names, times, positions, reason):
    velocities = [[0.0] * len(names), [12.0, 0.0, 0.0]] if what == "beyond a limit" else None
    with pytest.raises(PlanningError, match=reason):
        p3.check_trajectory(_traj(names, times, positions, velocities))


def test_a_supplied_trajectory_of_one_later_point_starts_from_the_arm_at_rest(p3):
    start, goal = np.array([0.1, -0.2, 0.3]), np.array([0.3, -0.1, 0.5])
    checked = p3.check_trajectory(_traj(["joint2", "joint3", "joint1"], [2.0], [goal[[1, 2, 0]]]), start)
    assert checked.times().tolist() == [0.0, 2.0]
    assert np.allclose(checked.positions(), [start, goal]) and not checked.velocities().any()
    with pytest.raises(PlanningError, match="leaves the velocity limits of joint1 between t = 0.000 s and 0.010 s"):
        p3.check_trajectory(_traj(p3.joint_names, [0.01], [goal]), start)


def test_the_planners_own_trajectories_pass_its_check_with_times_in_nanoseconds(p3):
    q0 = np.array([0.0, -0.3, 0.6])
    for plan in (p3.ptp(q0, JointGoal([1.0, 0.2, -0.5])), p3.plan(q0, JointGoal([-1.0, 0.4, 0.5]), time_budget=BUDGET),
                 p3.lin(q0, (0.25, 0.1, 0.35), speed=0.25)):
        rounded = [TrajectoryPoint(round(p.time_from_start * 1e9) / 1e9, p.positions, p.velocities, p.accelerations)
                   for p in plan.trajectory.points]                  # as rospy.Duration carries them
        checked = p3.check_trajectory(JointTrajectory(p3.joint_names, rounded), q0)
        assert np.array_equal(checked.positions(), plan.trajectory.positions()), plan.kind
