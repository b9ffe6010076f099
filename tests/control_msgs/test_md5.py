"""Wire-compatibility tests for the workspace's control_msgs and controller_manager_msgs packages.

ROS 1 peers accept a connection only when the md5sum of the message type
matches; users' code and tools (MoveIt, rqt, controller_manager_msgs.utils)
also name the package.  The workspace carries the control_msgs 1.5.2
(kinetic-devel) and controller_manager_msgs 0.20.0 (ros_control noetic-devel)
definitions under those names, so every generated class must carry the
original type name and exactly the md5sum that the original ROS type publishes.

Every expected value below is copied from a public generated source (the
comment on each line names the repository and file).  None of them was
computed locally.

Run after building the workspace and sourcing its devel/setup.bash:

    python -m pytest tests/control_msgs

The imports are deliberately unguarded: if the packages were not built the
module fails to import and the run fails; it must never be skipped.
"""

import io

import genpy
import pytest

import control_msgs.msg
import control_msgs.srv
import controller_manager_msgs.msg
import controller_manager_msgs.srv
import modbot_msgs.msg
import modbot_msgs.srv
from control_msgs.msg import FollowJointTrajectoryGoal, JointTolerance
from controller_manager_msgs.srv import SwitchController, SwitchControllerRequest, SwitchControllerResponse
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

# Abbreviations for the published sources (rosserial ros_lib headers that
# were generated from the original ROS 1 packages and committed to GitHub).
_STM32 = "oussemajelassi/ROS_STM32 @80c0e7be ros_lib/control_msgs/"
_ARIPS = "jgdo/arips_arm @61e70730 ros_lib/controller_manager_msgs/"
_ARIPS_OLD = "jgdo/arips_arm @3c5cae04 ros_lib/controller_manager_msgs/"
# Generated files found by content in the public code index, which gives no repository for them.
_INDEXED = "content-indexed public generated file (repository not named by the index): "
_GYM = ("zhaolongkzz/gym_gazebo_kinetic @fe2326b4 gym_gazebo/envs/installation/"
        "gym_ws/devel/share/gennodejs/ros/controller_manager_msgs/srv/")

# More generated files found by content (Swift msgbuilder, rosserial ros_lib, roslisp).
_SWIFT = _INDEXED + "Swift msgbuilder control_msgs/"
_ROSLIB = _INDEXED + "rosserial ros_lib control_msgs/"
_LISP = _INDEXED + "roslisp control_msgs/"

# Published md5sums of the original message types, keyed by "<package>/<Name>".
PUBLISHED_MSG_MD5 = {
    # --- control_msgs/FollowJointTrajectory action ---------------------------
    "control_msgs/FollowJointTrajectoryAction": "bc4f9b743838566551c0390c65f1a248",  # _STM32 FollowJointTrajectoryAction.h
    "control_msgs/FollowJointTrajectoryActionGoal": "cff5c1d533bf2f82dd0138d57f4304bb",  # _STM32 FollowJointTrajectoryActionGoal.h
    "control_msgs/FollowJointTrajectoryActionResult": "c4fb3b000dc9da4fd99699380efcc5d9",  # _STM32 FollowJointTrajectoryActionResult.h
    "control_msgs/FollowJointTrajectoryActionFeedback": "d8920dc4eae9fc107e00999cce4be641",  # _STM32 FollowJointTrajectoryActionFeedback.h
    "control_msgs/FollowJointTrajectoryGoal": "69636787b6ecbde4d61d711979bc7ecb",  # _STM32 FollowJointTrajectoryGoal.h
    "control_msgs/FollowJointTrajectoryResult": "493383b18409bfb604b4e26c676401d2",  # _STM32 FollowJointTrajectoryResult.h
    "control_msgs/FollowJointTrajectoryFeedback": "10817c60c2486ef6b33e97dcd87f4474",  # _STM32 FollowJointTrajectoryFeedback.h
    # --- control_msgs/GripperCommand action ----------------------------------
    "control_msgs/GripperCommandAction": "950b2a6ebe831f5d4f4ceaba3d8be01e",  # _STM32 GripperCommandAction.h
    "control_msgs/GripperCommandActionGoal": "aa581f648a35ed681db2ec0bf7a82bea",  # _STM32 GripperCommandActionGoal.h
    "control_msgs/GripperCommandActionResult": "143702cb2df0f163c5283cedc5efc6b6",  # _STM32 GripperCommandActionResult.h
    "control_msgs/GripperCommandActionFeedback": "653dff30c045f5e6ff3feb3409f4558d",  # _STM32 GripperCommandActionFeedback.h
    "control_msgs/GripperCommandGoal": "86fd82f4ddc48a4cb6856cfa69217e43",  # _STM32 GripperCommandGoal.h
    "control_msgs/GripperCommandResult": "e4cbff56d3562bcf113da5a5adeef91f",  # _STM32 GripperCommandResult.h
    "control_msgs/GripperCommandFeedback": "e4cbff56d3562bcf113da5a5adeef91f",  # _STM32 GripperCommandFeedback.h
    # --- control_msgs messages -----------------------------------------------
    "control_msgs/GripperCommand": "680acaff79486f017132a7f198d40f08",  # _STM32 GripperCommand.h
    "control_msgs/JointTolerance": "f544fe9c16cf04547e135dd6063ff5be",  # _STM32 JointTolerance.h
    "control_msgs/JointControllerState": "987ad85e4756f3aef7f1e5e7fe0595d1",  # _STM32 JointControllerState.h
    "control_msgs/JointTrajectoryControllerState": "10817c60c2486ef6b33e97dcd87f4474",  # _STM32 JointTrajectoryControllerState.h
    "control_msgs/JointJog": "1685da700c8c2e1254afc92a5fb89c96",  # _SWIFT JointJog.swift
    "control_msgs/PidState": "b138ec00e886c10e73f27e8712252ea6",  # _SWIFT PidState.swift
    "control_msgs/PointHeadGoal": "8b92b1cd5e06c8a94c917dc3209a4c1d",  # _ROSLIB PointHeadGoal.h
    "control_msgs/SingleJointPositionGoal": "fbaaa562a23a013fd5053e5f72cbb35c",  # _LISP SingleJointPositionGoal.lisp
    # --- controller_manager_msgs messages ------------------------------------
    "controller_manager_msgs/ControllerState": "aeb6b261d97793ab74099a3740245272",  # _ARIPS ControllerState.h
    "controller_manager_msgs/HardwareInterfaceResources": "f25b55cbf1d1f76e82e5ec9e83f76258",  # _ARIPS HardwareInterfaceResources.h
}

# Published md5sums of service types and of their request/response halves, keyed by "<package>/<Name>".
PUBLISHED_SRV_MD5 = {
    # --- control_msgs/QueryTrajectoryState -----------------------------------
    "control_msgs/QueryTrajectoryState": "ec93cdecbd8062d761aa52b7c90cd44b",  # _INDEXED gennodejs QueryTrajectoryState.js
    "control_msgs/QueryTrajectoryStateRequest": "556a4fb76023a469987922359d08a844",  # _STM32 QueryTrajectoryState.h
    "control_msgs/QueryTrajectoryStateResponse": "1f1a6554ad060f44d013e71868403c1a",  # _STM32 QueryTrajectoryState.h
    # --- controller_manager_msgs/ListControllers -----------------------------
    "controller_manager_msgs/ListControllersRequest": "d41d8cd98f00b204e9800998ecf8427e",  # _ARIPS ListControllers.h
    "controller_manager_msgs/ListControllersResponse": "1341feb2e63fa791f855565d0da950d8",  # _ARIPS ListControllers.h
    # --- controller_manager_msgs/ListControllerTypes -------------------------
    "controller_manager_msgs/ListControllerTypes": "c1d4cd11aefa9f97ba4aeb5b33987f4e",  # _GYM ListControllerTypes.js (module.exports md5sum)
    "controller_manager_msgs/ListControllerTypesRequest": "d41d8cd98f00b204e9800998ecf8427e",  # _ARIPS ListControllerTypes.h
    "controller_manager_msgs/ListControllerTypesResponse": "c1d4cd11aefa9f97ba4aeb5b33987f4e",  # _ARIPS ListControllerTypes.h
    # --- controller_manager_msgs/LoadController ------------------------------
    "controller_manager_msgs/LoadController": "647e5c54b8d6468952d8d31f1efe96c0",  # _GYM LoadController.js (module.exports md5sum)
    "controller_manager_msgs/LoadControllerRequest": "c1f3d28f1b044c871e6eff2e9fc3c667",  # _ARIPS LoadController.h
    "controller_manager_msgs/LoadControllerResponse": "6f6da3883749771fac40d6deb24a8c02",  # _ARIPS LoadController.h
    # --- controller_manager_msgs/UnloadController ----------------------------
    "controller_manager_msgs/UnloadController": "647e5c54b8d6468952d8d31f1efe96c0",  # _GYM UnloadController.js (module.exports md5sum)
    "controller_manager_msgs/UnloadControllerRequest": "c1f3d28f1b044c871e6eff2e9fc3c667",  # _ARIPS_OLD UnloadController.h
    "controller_manager_msgs/UnloadControllerResponse": "6f6da3883749771fac40d6deb24a8c02",  # _ARIPS_OLD UnloadController.h
    # --- controller_manager_msgs/SwitchController (Noetic) -------------------
    "controller_manager_msgs/SwitchController": "b29a7abc673b2c54c14b54e50f8d06a5",  # _INDEXED gennodejs SwitchController.js
    "controller_manager_msgs/SwitchControllerRequest": "36d99a977432b71d4bf16ce5847949d7",  # _INDEXED gennodejs SwitchController.js and rosserial SwitchController.h
    "controller_manager_msgs/SwitchControllerResponse": "6f6da3883749771fac40d6deb24a8c02",  # _ARIPS SwitchController.h
}

# md5sum of the *pre-Noetic* controller_manager_msgs/SwitchControllerRequest
# (start_controllers, stop_controllers, strictness only; no start_asap/timeout).
# Published in _ARIPS SwitchController.h.  controller_manager_msgs must carry the Noetic
# definition, so its request must NOT have this md5sum.
PRE_NOETIC_SWITCH_CONTROLLER_REQUEST_MD5 = "434da54adc434a5af5743ed711fd6ba1"  # _ARIPS SwitchController.h


MODULES = {"control_msgs": (control_msgs.msg, control_msgs.srv),
           "controller_manager_msgs": (controller_manager_msgs.msg, controller_manager_msgs.srv)}


@pytest.mark.parametrize("kind, key", [(0, k) for k in sorted(PUBLISHED_MSG_MD5)] +
                         [(1, k) for k in sorted(PUBLISHED_SRV_MD5)])
def test_md5_matches_published_original(kind, key):
    """kind 0: a message (or action part), 1: a service or its request / response."""
    package, name = key.split("/")
    cls = getattr(MODULES[package][kind], name)
    assert cls._type == key
    assert cls._md5sum == (PUBLISHED_MSG_MD5, PUBLISHED_SRV_MD5)[kind][key]


def _generated(module):
    return {n for n, c in vars(module).items() if isinstance(c, type) and hasattr(c, "_md5sum")}


def test_the_upstream_packages_have_every_upstream_type():
    """control_msgs 1.5.2 and controller_manager_msgs 0.20.0 carry these definitions, all of them."""
    actions = ("FollowJointTrajectory", "GripperCommand", "JointTrajectory", "PointHead", "SingleJointPosition")
    parts = ("Action", "ActionGoal", "ActionResult", "ActionFeedback", "Goal", "Result", "Feedback")
    assert _generated(control_msgs.msg) == {a + p for a in actions for p in parts} | {
        "GripperCommand", "JointControllerState", "JointJog", "JointTolerance", "JointTrajectoryControllerState",
        "PidState"}
    assert _generated(control_msgs.srv) >= {"QueryCalibrationState", "QueryTrajectoryState"}
    assert _generated(controller_manager_msgs.msg) == {
        "ControllerState", "ControllerStatistics", "ControllersStatistics", "HardwareInterfaceResources"}
    assert {n for n in _generated(controller_manager_msgs.srv) if not n.endswith(("Request", "Response"))} == {
        "ListControllerTypes", "ListControllers", "LoadController", "ReloadControllerLibraries",
        "SwitchController", "UnloadController"}


def test_reload_controller_libraries_is_the_upstream_definition():
    srv = controller_manager_msgs.srv
    assert srv.ReloadControllerLibraries._type == "controller_manager_msgs/ReloadControllerLibraries"
    assert srv.ReloadControllerLibrariesRequest.__slots__ == ["force_kill"]
    assert srv.ReloadControllerLibrariesRequest._slot_types == ["bool"]
    assert srv.ReloadControllerLibrariesResponse._md5sum == PUBLISHED_SRV_MD5["controller_manager_msgs/LoadControllerResponse"]


def test_modbot_msgs_keeps_only_modbots_own_types():
    assert _generated(modbot_msgs.msg) == {"MotionGoal", "GripperServoCommand", "GripperServoState"}
    own = {n for n in _generated(modbot_msgs.srv) if not n.endswith(("Request", "Response"))}
    assert own == {"Plan", "Ptp", "Lin", "Execute", "SceneAdd", "SceneObject", "SceneAttach", "SceneList",
                   "SpawnObject", "RemoveObject", "GetObjectPose"}


def test_switch_controller_is_the_noetic_definition():
    assert SwitchControllerRequest.BEST_EFFORT == 1
    assert SwitchControllerRequest.STRICT == 2
    assert SwitchController._type == "controller_manager_msgs/SwitchController"
    assert SwitchController._request_class is SwitchControllerRequest
    assert SwitchController._response_class is SwitchControllerResponse
    assert SwitchControllerRequest.__slots__ == [
        "start_controllers", "stop_controllers", "strictness",
        "start_asap", "timeout"]
    assert SwitchControllerRequest._slot_types == [
        "string[]", "string[]", "int32", "bool", "float64"]
    assert SwitchControllerResponse.__slots__ == ["ok"]
    assert (SwitchControllerRequest._md5sum
            != PRE_NOETIC_SWITCH_CONTROLLER_REQUEST_MD5)

    req = SwitchControllerRequest(
        start_controllers=["arm_controller"],
        stop_controllers=["gripper_controller", "joint_state_controller"],
        strictness=SwitchControllerRequest.STRICT,
        start_asap=True,
        timeout=2.5)
    buf = io.BytesIO()
    req.serialize(buf)
    back = SwitchControllerRequest()
    back.deserialize(buf.getvalue())
    assert back == req
    assert back.strictness == 2 and back.start_asap is True
    assert back.timeout == 2.5


def _two_joint_goal():
    names = ["shoulder_joint", "elbow_joint"]
    points = [
        JointTrajectoryPoint(positions=[0.0, 0.0], velocities=[0.0, 0.0],
                             accelerations=[0.0, 0.0], effort=[1.5, -0.5],
                             time_from_start=genpy.Duration(0)),
        JointTrajectoryPoint(positions=[0.75, -1.25], velocities=[0.1, -0.2],
                             accelerations=[0.0, 0.0], effort=[],
                             time_from_start=genpy.Duration(2, 500000000)),
    ]
    traj = JointTrajectory(joint_names=names, points=points)
    traj.header.stamp = genpy.Time(1700000000, 123456789)
    traj.header.frame_id = "base_link"
    return FollowJointTrajectoryGoal(
        trajectory=traj,
        path_tolerance=[
            JointTolerance(name="shoulder_joint", position=0.1,
                           velocity=0.5, acceleration=-1.0),
            JointTolerance(name="elbow_joint", position=0.2,
                           velocity=0.0, acceleration=0.0),
        ],
        goal_tolerance=[
            JointTolerance(name="shoulder_joint", position=0.01,
                           velocity=0.01, acceleration=0.0),
        ],
        goal_time_tolerance=genpy.Duration(0, 250000000))


def test_follow_joint_trajectory_goal_round_trip():
    goal = _two_joint_goal()
    buf = io.BytesIO()
    goal.serialize(buf)
    data = buf.getvalue()

    back = FollowJointTrajectoryGoal()
    back.deserialize(data)

    assert back == goal
    assert back.trajectory.joint_names == ["shoulder_joint", "elbow_joint"]
    assert len(back.trajectory.points) == 2
    assert list(back.trajectory.points[1].positions) == [0.75, -1.25]
    assert list(back.trajectory.points[0].effort) == [1.5, -0.5]
    assert back.trajectory.points[1].time_from_start == genpy.Duration(2, 500000000)
    assert back.trajectory.header.frame_id == "base_link"
    assert [t.name for t in back.path_tolerance] == [
        "shoulder_joint", "elbow_joint"]
    assert back.path_tolerance[0].acceleration == -1.0
    assert back.goal_tolerance[0].position == 0.01
    assert back.goal_time_tolerance == genpy.Duration(0, 250000000)

    # Re-serialising the decoded goal yields the very same bytes.
    again = io.BytesIO()
    back.serialize(again)
    assert again.getvalue() == data


def test_ros_tools_resolve_the_type_names():
    """What rostopic, rosservice and axclient do with a type name read from the graph."""
    import roslib.message
    assert roslib.message.get_message_class("control_msgs/FollowJointTrajectoryActionGoal") is \
        control_msgs.msg.FollowJointTrajectoryActionGoal
    assert roslib.message.get_service_class("controller_manager_msgs/SwitchController") is SwitchController
