"""The demo's cycles on the live graph: build the cell (demo_cell.py) in the simulation and in the
planning scene, teach its points into a point store, then per cycle feed the object at A (with a
seeded feed error), run the pick-and-place program through the headless program runner (the
planner's PTP and the gripper action, exactly as ``modbot program run`` does) and read where the
object came to rest from ``/sim/get_pose``.

What the operator would watch is recorded alongside: every gripper result
(``/gripper/gripper_action/result``), every trajectory controller result and the controller's
tracking error (``/<controller>/state``) while a trajectory runs. Each result carries the
simulated times its goal was sent and its result was (``sent``, ``done``, s), and a gripper
result the object's position when it came (``box``, m, at simulated time ``box_stamp``): where two
runs of one seed part, these say whether an action started at another simulated time, and
whether the grasp or the release differed.
"""
import threading
import time

import numpy as np
import rospy

from control_msgs.msg import (FollowJointTrajectoryActionGoal, FollowJointTrajectoryActionResult,
                              GripperCommandActionGoal, GripperCommandActionResult, JointTrajectoryControllerState)
from modbot_kdl.conversions_ros import pose_msg
from modbot_msgs.srv import GetObjectPose, RemoveObject, SpawnObject
from modbot_program import BackendError, PointStore, Pose, ProgramError, Runner, parse_program
from modbot_program.backend_ros import RosBackend
from modbot_program.client_ros import MotionClient
from modbot_bringup.demo_cell import JOINTS, PROGRAM, Cell

SETTLE = 0.5            # s (simulated) for a fed object to come to rest
GOAL_STATUS = {3: "succeeded", 4: "aborted", 2: "preempted", 5: "rejected"}


class DemoError(RuntimeError):
    """The demo could not go on; the message says what failed."""


class Recorder:
    """Gripper results, controller results and tracking errors as they are published."""

    def __init__(self, controller, obj="box"):
        self.lock = threading.Lock()
        self._obj = obj
        self._get_pose = rospy.ServiceProxy("/sim/get_pose", GetObjectPose)
        self.grips, self.motions = [], []
        self.tracking = []                        # (ROS time s, error per joint rad) while moving
        self._commands = {}                       # gripper goal id -> (commanded opening m, sent s)
        self._sent = {}                           # trajectory goal id -> sent (s)
        self._subs = [
            rospy.Subscriber("/gripper/gripper_action/goal", GripperCommandActionGoal, self._grip_goal),
            rospy.Subscriber("/gripper/gripper_action/result", GripperCommandActionResult, self._grip),
            rospy.Subscriber(f"/{controller}/follow_joint_trajectory/goal", FollowJointTrajectoryActionGoal,
                             self._motion_goal),
            rospy.Subscriber(f"/{controller}/follow_joint_trajectory/result", FollowJointTrajectoryActionResult,
                             self._motion),
            rospy.Subscriber(f"/{controller}/state", JointTrajectoryControllerState, self._state, queue_size=100)]

    def _grip_goal(self, msg):
        with self.lock:
            self._commands[msg.goal_id.id] = (msg.goal.command.position, msg.header.stamp.to_sec())

    def _grip(self, msg):
        r = msg.result
        try:
            pose = self._get_pose(name=self._obj)
        except rospy.ServiceException:            # the simulation went away: the result is still recorded
            pose = None
        p = pose.pose.pose.position if pose is not None and pose.success else None
        box = {"box": [p.x, p.y, p.z], "box_stamp": pose.pose.header.stamp.to_sec()} if p is not None else {}
        with self.lock:
            opening, sent = self._commands.pop(msg.status.goal_id.id, (None, None))
            self.grips.append({"command": "unknown" if opening is None else "close" if opening == 0.0 else "open",
                               "status": GOAL_STATUS.get(msg.status.status, str(msg.status.status)),
                               "text": msg.status.text, "position": r.position, "effort": r.effort,
                               "stalled": r.stalled, "reached_goal": r.reached_goal,
                               "sent": sent, "done": msg.header.stamp.to_sec(), **box})

    def _motion_goal(self, msg):
        with self.lock:
            self._sent[msg.goal_id.id] = msg.header.stamp.to_sec()

    def _motion(self, msg):
        with self.lock:
            self.motions.append({"status": GOAL_STATUS.get(msg.status.status, str(msg.status.status)),
                                 "error_code": msg.result.error_code, "text": msg.status.text or msg.result.error_string,
                                 "sent": self._sent.pop(msg.status.goal_id.id, None), "done": msg.header.stamp.to_sec()})

    def _state(self, msg):
        if not any(abs(v) > 1e-9 for v in msg.desired.velocities):
            return                                # at rest: holding, not tracking
        with self.lock:
            self.tracking.append((msg.header.stamp.to_sec(), list(msg.error.positions)))

    def mark(self):
        with self.lock:
            return len(self.grips), len(self.motions), len(self.tracking)

    def since(self, mark):
        g, m, t = mark
        with self.lock:
            return self.grips[g:], self.motions[m:], self.tracking[t:]

    def close(self):
        for s in self._subs:
            s.unregister()


class DemoRos:
    """The cell on the graph. ``cell``: a demo_cell.Cell; ``points_path``: the point store to teach
    into; ``controller``: the trajectory controller the planner executes through."""

    def __init__(self, cell, points_path, controller, timeout=30.0, log=print):
        self.cell, self.log = cell, log
        for name in ("spawn", "remove", "get_pose"):
            rospy.wait_for_service(f"/sim/{name}", timeout=timeout)
        self._spawn = rospy.ServiceProxy("/sim/spawn", SpawnObject)
        self._remove = rospy.ServiceProxy("/sim/remove", RemoveObject)
        self._get_pose = rospy.ServiceProxy("/sim/get_pose", GetObjectPose)
        self.motion = MotionClient(controller=controller, timeout=timeout)
        self.recorder = Recorder(controller)
        self.backend = RosBackend(timeout=timeout, client=self.motion)
        self.points_path = points_path
        self.program = None

    # --- set-up -------------------------------------------------------------------------------
    def build(self):
        """The fixtures in the simulation and the planning scene; the points; the parsed program."""
        for solid in self.cell.fixtures:
            self._spawn_solid(solid)
            self.motion.add_box(solid.name, solid.size, solid.centre, solid.orientation)
        tip = "tcp"
        with PointStore(self.points_path) as store:
            for name, q in self.cell.points.items():
                store.teach(name, JOINTS, q.tolist(), pose=Pose.from_matrix(self.cell.tcp(q), tip))
            points = {p.name: p for p in store.list()}
        self.program = parse_program(PROGRAM, points)
        self.log(f"cell: nest at A {self._mm(self.cell.pick)}, pedestal at B {self._mm(self.cell.place)}; "
                 f"points {', '.join(self.cell.points)} taught into {self.points_path}")

    @staticmethod
    def _mm(p):
        return "(" + ", ".join(f"{1e3 * c:.1f}" for c in p) + ") mm"

    def _spawn_solid(self, solid):
        """Spawn ``solid`` in the simulation, in place of any object of its name."""
        self._remove(name=solid.name)             # absent: answered with success False, ignored
        r = self._spawn(name=solid.name, shape="box", size=list(map(float, solid.size)), pose=pose_msg(solid.centre, solid.orientation),
                        mass=float(solid.mass), friction=float(solid.friction))
        if not r.success:
            raise DemoError(f"/sim/spawn {solid.name}: {r.message}")

    def object_position(self, name="box"):
        r = self._get_pose(name=name)
        if not r.success:
            raise DemoError(f"/sim/get_pose {name}: {r.message}")
        p = r.pose.pose.position
        return np.array([p.x, p.y, p.z])

    # --- cycles -------------------------------------------------------------------------------
    def feed(self, offset):
        """Put a new object at A with the feed error ``offset`` (m); where it came to rest."""
        self._spawn_solid(self.cell.fed_box(offset))
        rospy.sleep(SETTLE)
        return self.object_position()

    def cycle(self, offset):
        """Feed, run the program once; a dict of what happened (positions in m, times in s)."""
        fed = self.feed(offset)
        mark = self.recorder.mark()
        t0, wall0 = rospy.get_time(), time.monotonic()
        runner = Runner(self.program, self.backend)
        runner.start()
        result = runner.wait()
        t1 = rospy.get_time()
        rospy.sleep(SETTLE)                       # the released object settles on B
        grips, motions, tracking = self.recorder.since(mark)
        return {"offset": list(offset), "fed": fed.tolist(), "placed": self.object_position().tolist(),
                "ok": result.ok, "message": result.message, "cycle_time": t1 - t0,
                "wall_time": time.monotonic() - wall0, "grips": grips, "motions": motions,
                "tracking": tracking}

    def close(self):
        self.recorder.close()
        self.backend.close()


def run_demo(controller, points_path, cycles, seed, feed_error, log=print):
    """The demo's cycles on the running graph, this process being the node /modbot_demo:
    (the Cell, the cycles' records). Stops after the first failed cycle."""
    from modbot_kdl.model import RobotModel
    rospy.init_node("modbot_demo", disable_signals=True)
    cell = Cell(RobotModel.from_config("thesis_3dof", tip_link="tcp"))
    try:
        demo = DemoRos(cell, points_path, controller, log=log)
    except (rospy.ROSException, BackendError) as e:         # a server that never came up
        raise DemoError(str(e)) from None
    rng = np.random.default_rng(seed)
    records = []
    try:
        demo.build()
        for k in range(cycles):
            record = demo.cycle(rng.uniform(-feed_error, feed_error, 2))
            records.append(record)
            d = np.linalg.norm(np.array(record["placed"]) - cell.place) * 1e3
            log(f"cycle {k + 1}/{cycles}: " + (f"placed {d:.3f} mm from B" if record["ok"] else
                                               f"FAILED: {record['message']}") + f" in {record['cycle_time']:.2f} s")
            if not record["ok"]:
                break
    except (rospy.ServiceException, BackendError, ProgramError) as e:      # a node that went away
        raise DemoError(f"{type(e).__name__}: {e}") from None
    finally:
        demo.close()
        rospy.signal_shutdown("demo done")
    return cell, records
