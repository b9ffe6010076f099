"""ROS side of the planner: services, the current state, execution and RViz markers.

Services under ``/planner/``: ``plan``, ``ptp``, ``lin`` (modbot_msgs Plan/Ptp/Lin with a
MotionGoal), ``execute`` (a trajectory from elsewhere, joints in any order: first held to the
joint limits and certified against the current scene as the planner's own are, then sent through
the trajectory controller's ``follow_joint_trajectory`` action with its positions, velocities
(zero where none are given) and times — the cubics certification checked; wait, monitor, report
the controller's result), and the scene (objects in ``base_link`` only): ``scene/add``, ``scene/remove``,
``scene/list``, ``scene/clear``, ``scene/attach``, ``scene/detach``. The start of every motion is
the latest ``/joint_states``. Topics: ``/planner/path`` (MarkerArray of the planned tip path),
``/planner/preview`` (sensor_msgs/JointState: the planned motion played back once),
``/planner/scene/markers`` (MarkerArray of the world and attached objects, latched).
Named goals are points of the point store (``~points_db``), read when asked for.
"""
import threading

import actionlib
import numpy as np
import rospy
from geometry_msgs.msg import Point, PoseStamped
from sensor_msgs.msg import JointState
from std_msgs.msg import ColorRGBA
from std_srvs.srv import Trigger, TriggerResponse
from trajectory_msgs.msg import JointTrajectory as JointTrajectoryMsg
from trajectory_msgs.msg import JointTrajectoryPoint
from visualization_msgs.msg import Marker, MarkerArray

from control_msgs.msg import FollowJointTrajectoryAction, FollowJointTrajectoryGoal
from modbot_msgs.msg import MotionGoal
from modbot_msgs.srv import (Execute, ExecuteResponse, Lin, LinResponse, Plan, PlanResponse, Ptp, PtpResponse,
                             SceneAdd, SceneAddResponse, SceneAttach, SceneAttachResponse, SceneList,
                             SceneListResponse, SceneObject, SceneObjectResponse)
from modbot_kdl.conversions_ros import matrix_to_pose, pose_to_matrix
from modbot_planner.errors import PlanningError
from modbot_planner.goals import JointGoal, NamedGoal, PoseGoal
from modbot_planner.planning import DEFAULT_PLANNER
from modbot_planner.scene import Box, Cylinder, Plane, Sphere
from modbot_planner.timing import JointTrajectory, TrajectoryPoint
from modbot_program.points import PointError, PointStore

SUCCESSFUL = 0
FRAME = "base_link"
FRAMES = ("", FRAME, "/" + FRAME)      # the frame_ids of scene objects and pose goals
PREVIEW_SAMPLES = 500                # at most this many states of the tip path and its playback


def trajectory_msg(traj):
    """Positions, velocities and times only: the controller then interpolates the same cubics the
    time parameterization checked against the limits (with accelerations it would use quintics,
    which can overshoot the acceleration limit between the points)."""
    msg = JointTrajectoryMsg(joint_names=list(traj.joint_names))
    for p in traj.points:
        msg.points.append(JointTrajectoryPoint(positions=list(p.positions), velocities=list(p.velocities),
                                               time_from_start=rospy.Duration.from_sec(p.time_from_start)))
    return msg


def trajectory_from_msg(msg):
    n = len(msg.joint_names)
    points = []
    for p in msg.points:
        points.append(TrajectoryPoint(p.time_from_start.to_sec(), np.array(p.positions, float),
                                      np.array(p.velocities or [0.0] * n, float),
                                      np.array(p.accelerations or [0.0] * n, float)))
    return JointTrajectory(list(msg.joint_names), points)


class PlannerRos:
    def __init__(self, planner, controller="arm_controller", points_db=None, default_velocity_scaling=0.5,
                 time_budget=5.0):
        self.p = planner
        self.lock = threading.Lock()
        self.points_db = points_db
        self.default_velocity_scaling = default_velocity_scaling
        self.time_budget = time_budget
        self._state, self._seen = np.zeros(planner.n), set()
        self._state_lock = threading.Lock()
        self._previews = 0                       # previews started (a newer one stops the older)
        self.sub = rospy.Subscriber("/joint_states", JointState, self._on_joint_states, queue_size=10)
        self.action_ns = f"/{controller}/follow_joint_trajectory"
        self.action = actionlib.ActionClient(self.action_ns, FollowJointTrajectoryAction)
        self.path_pub = rospy.Publisher("/planner/path", MarkerArray, queue_size=1, latch=True)
        self.preview_pub = rospy.Publisher("/planner/preview", JointState, queue_size=10)
        self.scene_pub = rospy.Publisher("/planner/scene/markers", MarkerArray, queue_size=1, latch=True)
        ns = "/planner"
        self.services = [
            rospy.Service(f"{ns}/plan", Plan, self._plan), rospy.Service(f"{ns}/ptp", Ptp, self._ptp),
            rospy.Service(f"{ns}/lin", Lin, self._lin), rospy.Service(f"{ns}/execute", Execute, self._execute),
            rospy.Service(f"{ns}/scene/add", SceneAdd, self._scene_add),
            rospy.Service(f"{ns}/scene/remove", SceneObject, self._scene_remove),
            rospy.Service(f"{ns}/scene/list", SceneList, self._scene_list),
            rospy.Service(f"{ns}/scene/clear", Trigger, self._scene_clear),
            rospy.Service(f"{ns}/scene/attach", SceneAttach, self._scene_attach),
            rospy.Service(f"{ns}/scene/detach", SceneObject, self._scene_detach),
        ]
        self._publish_scene()

    # state and goals
    def _on_joint_states(self, msg):
        positions = dict(zip(msg.name, msg.position))
        with self._state_lock:
            for i, name in enumerate(self.p.joint_names):
                if name in positions:
                    self._state[i] = positions[name]
                    self._seen.add(name)

    def current(self):
        with self._state_lock:
            if len(self._seen) < self.p.n:
                raise PlanningError("no /joint_states for the arm yet (is the joint_state_controller running?)")
            return self._state.copy()

    def _goal(self, g):
        if g.type == MotionGoal.JOINT:
            if g.joint_names:
                missing = [j for j in self.p.joint_names if j not in g.joint_names]
                if missing or len(g.joint_names) != len(g.positions):
                    raise PlanningError(f"joint goal: give every joint of {', '.join(self.p.joint_names)} "
                                        f"with one position each")
                by_name = dict(zip(g.joint_names, g.positions))
                return JointGoal([by_name[j] for j in self.p.joint_names])
            return JointGoal(list(g.positions))
        if g.type == MotionGoal.POSE:
            _check_frame(g.pose.header.frame_id, "pose goals")
            return PoseGoal(pose_to_matrix(g.pose.pose), g.link or None, "position" if g.position_only else None)
        if g.type == MotionGoal.NAMED:
            self._load_point(g.name)
            return NamedGoal(g.name)
        raise PlanningError(f"unknown goal type '{g.type}'; allowed: joint, pose, named")

    def _load_point(self, name):
        try:
            with PointStore(self.points_db or None, create=False) as store:   # None: $ROS_HOME/modbot/points.db
                by_name = store.get(name).joints()
        except PointError as e:                        # names the point and the known ones, or the file
            raise PlanningError(str(e)) from None
        missing = [j for j in self.p.joint_names if j not in by_name]
        if missing:
            raise PlanningError(f"point '{name}' has no value for {', '.join(missing)}")
        self.p.add_named_point(name, [by_name[j] for j in self.p.joint_names])

    # services
    def _scaling(self, v, default):
        """0 (unset) is the default; anything else is the caller's, for the planner to accept or refuse."""
        return default if v == 0 else v

    def _run(self, kind, build, response_cls, execute=False, **fields):
        try:
            with self.lock:
                plan = build(self.current())
        except PlanningError as e:
            rospy.logwarn(f"/planner/{kind}: {e}")
            out = response_cls(success=False, message=str(e), **fields)
            if e.plan is not None and hasattr(out, "fraction"):        # a LIN that stopped part-way
                out.fraction, out.trajectory = e.plan.fraction, trajectory_msg(e.plan.trajectory)
            return out
        self._show(plan.trajectory)
        out = response_cls(success=True, message=plan.message, trajectory=trajectory_msg(plan.trajectory), **fields)
        for attr in ("planned_around", "fraction"):
            if hasattr(out, attr):
                setattr(out, attr, getattr(plan, attr))
        if kind == "plan":
            out.planning_time, out.termination = plan.planning_time, plan.stop
            out.path_length = plan.path_length
        if execute:
            ok, message, code = self.execute(plan.trajectory)
            out.success, out.error_code = ok, code
            if not ok:
                out.message = message
        return out

    def _plan(self, req):
        return self._run("plan", lambda q: self.p.plan(
            q, self._goal(req.goal), req.planner_id or DEFAULT_PLANNER, req.time_budget or self.time_budget,
            self._scaling(req.velocity_scaling, 1.0), self._scaling(req.acceleration_scaling, 1.0)), PlanResponse)

    def _ptp(self, req):
        return self._run("ptp", lambda q: self.p.ptp(
            q, self._goal(req.goal), self._scaling(req.velocity_scaling, self.default_velocity_scaling),
            self._scaling(req.acceleration_scaling, 1.0)), PtpResponse, execute=req.execute)

    def _lin(self, req):
        return self._run("lin", lambda q: self.p.lin(
            q, self._goal(req.goal), req.speed or 0.1, None, 1.0, req.allow_partial), LinResponse, execute=req.execute)

    def _execute(self, req):
        """Run a trajectory from elsewhere: first checked and certified as the planner's own are."""
        try:
            with self.lock:
                traj = self.p.check_trajectory(trajectory_from_msg(req.trajectory), self.current())
            ok, message, code = self.execute(traj)
        except PlanningError as e:
            rospy.logwarn(f"/planner/execute: {e}")
            return ExecuteResponse(success=False, message=str(e), error_code=-1)
        return ExecuteResponse(success=ok, message=message, error_code=code)

    def execute(self, traj):
        """Send a trajectory to the controller and wait for its result: (ok, message, error code)."""
        if not self.action.wait_for_server(rospy.Duration(5.0)):
            raise PlanningError(f"no trajectory controller answers at {self.action_ns}")
        start = self.current()
        offset = np.abs(np.array(traj.points[0].positions) - start).max() if traj.points else 0.0
        if offset > 0.01:
            return False, (f"the trajectory starts {offset:.4f} rad away from the current state "
                           f"(more than 0.01 rad): plan again from here"), -1
        # a goal handle of an ActionClient tracks the goal from before it is sent, so an at-once
        # rejection is seen (a SimpleActionClient drops the transitions that beat its send_goal);
        # the result wakes this thread at once, so the next motion's start does not wait for a poll
        done = threading.Event()
        handle = self.action.send_goal(FollowJointTrajectoryGoal(trajectory=trajectory_msg(traj)),
                                       transition_cb=lambda gh: gh.get_comm_state() == actionlib.CommState.DONE
                                       and done.set())
        limit = traj.duration * 1.5 + 5.0
        deadline = rospy.get_time() + limit
        while handle.get_comm_state() != actionlib.CommState.DONE:
            if rospy.get_time() > deadline or rospy.is_shutdown():
                handle.cancel()
                return False, f"the controller did not finish within {limit:.1f} s (canceled)", -1
            done.wait(0.05)
        state, result = handle.get_goal_status(), handle.get_result()
        code = result.error_code if result is not None else -1
        ok = state == actionlib.GoalStatus.SUCCEEDED and code == SUCCESSFUL
        return ok, "executed" if ok else (result.error_string if result and result.error_string else
                                          f"controller finished in state {state}"), code

    # the scene
    def _scene_add(self, req):
        try:
            shape = {"box": lambda s: Box(tuple(s)), "sphere": lambda s: Sphere(*s),
                     "cylinder": lambda s: Cylinder(*s), "plane": lambda s: Plane()}[req.shape](list(req.size))
        except KeyError:
            return SceneAddResponse(success=False, message=f"unknown shape '{req.shape}'; allowed: box, sphere, cylinder, plane")
        except TypeError:
            return SceneAddResponse(success=False, message=f"wrong number of sizes ({len(req.size)}) for a {req.shape}")
        try:
            _check_frame(req.pose.header.frame_id, "scene objects")
            with self.lock:
                self.p.scene.add(req.name, shape, pose_to_matrix(req.pose.pose))
        except PlanningError as e:
            return SceneAddResponse(success=False, message=str(e))
        self._publish_scene()
        return SceneAddResponse(success=True, message=f"added {req.shape} '{req.name}'")

    def _scene_object(self, action, req):
        try:
            with self.lock:
                if action == "remove":
                    self.p.scene.remove(req.name)
                else:
                    self.p.detach(req.name, self.current())
        except PlanningError as e:
            return SceneObjectResponse(success=False, message=str(e))
        self._publish_scene()
        return SceneObjectResponse(success=True, message=f"{action}d '{req.name}'")

    def _scene_remove(self, req):
        return self._scene_object("remove", req)

    def _scene_detach(self, req):
        return self._scene_object("detach", req)

    def _scene_attach(self, req):
        try:
            with self.lock:
                self.p.attach(req.name, self.current(), req.link or None, list(req.touch_links) or None)
        except PlanningError as e:
            return SceneAttachResponse(success=False, message=str(e))
        self._publish_scene()
        return SceneAttachResponse(success=True, message=f"attached '{req.name}'")

    def _scene_clear(self, _):
        with self.lock:
            self.p.scene.clear()
        self._publish_scene()
        return TriggerResponse(success=True, message="scene cleared")

    def _objects(self):
        """(name, shape, pose 4x4, link or '') of every scene object."""
        out = [(n, o.shape, o.pose, "") for n, o in self.p.scene.world.items()]
        out += [(n, o.shape, o.pose, o.link) for n, o in self.p.scene.attached.items()]
        return out

    def _scene_list(self, _):
        r = SceneListResponse()
        with self.lock:
            for name, shape, T, link in self._objects():
                r.names.append(name)
                r.shapes.append(type(shape).__name__.lower())
                r.sizes.extend(_sizes(shape))
                r.poses.append(PoseStamped(pose=matrix_to_pose(T)))
                r.poses[-1].header.frame_id = link or FRAME
                r.attached_links.append(link)
        return r

    # RViz
    def _publish_scene(self):
        markers = MarkerArray(markers=[Marker(action=Marker.DELETEALL)])
        for k, (name, shape, T, link) in enumerate(self._objects()):
            m = Marker(ns="planning_scene", id=k, action=Marker.ADD, pose=matrix_to_pose(T))
            m.header.frame_id = link or FRAME
            m.color = ColorRGBA(0.2, 0.7, 0.3, 0.6) if not link else ColorRGBA(0.8, 0.5, 0.1, 0.8)
            if isinstance(shape, Box):
                m.type, (m.scale.x, m.scale.y, m.scale.z) = Marker.CUBE, shape.size
            elif isinstance(shape, Sphere):
                m.type, m.scale.x = Marker.SPHERE, 2 * shape.radius
                m.scale.y = m.scale.z = m.scale.x
            elif isinstance(shape, Cylinder):
                m.type, m.scale.x, m.scale.z = Marker.CYLINDER, 2 * shape.radius, shape.length
                m.scale.y = m.scale.x
            else:
                m.type, (m.scale.x, m.scale.y, m.scale.z) = Marker.CUBE, (2.0, 2.0, 0.001)
            markers.markers.append(m)
        self.scene_pub.publish(markers)

    def _show(self, traj):
        """Publish the tip path as a line strip and play the motion back on /planner/preview."""
        model = self.p.model
        strip = Marker(ns="planned_path", id=0, type=Marker.LINE_STRIP, action=Marker.ADD)
        strip.header.frame_id = FRAME
        strip.pose.orientation.w = 1.0
        strip.scale.x = 0.004
        strip.color = ColorRGBA(0.1, 0.4, 1.0, 1.0)
        times = np.linspace(0.0, traj.duration, min(PREVIEW_SAMPLES, max(2, int(traj.duration / 0.05) + 1)))
        samples = [traj.sample(t)[0] for t in times]
        for q in samples:
            x, y, z = model.fk(q)[:3, 3]
            strip.points.append(Point(x, y, z))
        self.path_pub.publish(MarkerArray(markers=[strip]))
        self._previews += 1
        threading.Thread(target=self._preview, args=(times, samples, self._previews), daemon=True).start()

    def _preview(self, times, samples, number):
        """Play a motion back on /planner/preview until it ends or a newer preview starts."""
        start = rospy.get_time()
        for t, q in zip(times, samples):
            while not rospy.is_shutdown() and rospy.get_time() - start < t:
                if number != self._previews:
                    return
                rospy.sleep(0.01)
            msg = JointState(name=list(self.p.joint_names), position=list(q))
            msg.header.stamp = rospy.Time.now()
            self.preview_pub.publish(msg)


def _check_frame(frame_id, what):
    if frame_id not in FRAMES:
        raise PlanningError(f"{what} are in {FRAME} (frame_id '{FRAME}' or empty), not '{frame_id}': "
                            f"the planner knows no transform from it")


def _sizes(shape):
    if isinstance(shape, Box):
        return list(shape.size)
    if isinstance(shape, Sphere):
        return [shape.radius]
    if isinstance(shape, Cylinder):
        return [shape.radius, shape.length]
    return []
