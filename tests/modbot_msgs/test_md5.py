"""Wire-compatibility tests for the modbot_msgs interface package.

ROS 1 peers accept a connection only when the md5sum of the message type
matches, not the package name.  modbot_msgs carries verbatim copies of the
control_msgs 1.5.x (kinetic-devel) and controller_manager_msgs (ros_control
noetic-devel) definitions, so every generated class must carry exactly the
md5sum that the original ROS type publishes.

Every expected value below is copied from a public generated source (the
comment on each line names the repository and file).  None of them was
computed locally.

Run after building the workspace and sourcing its devel/setup.bash:

    python -m pytest tests/modbot_msgs

The imports are deliberately unguarded: if modbot_msgs was not built the
module fails to import and the run fails; it must never be skipped.
"""

import io

import genpy
import pytest

import modbot_msgs.msg as modbot_msg
import modbot_msgs.srv as modbot_srv
from modbot_msgs.msg import (
    FollowJointTrajectoryGoal,
    JointTolerance,
)
from modbot_msgs.srv import (
    SwitchController,
    SwitchControllerRequest,
    SwitchControllerResponse,
)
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

# Published md5sums of the original message types (control_msgs/<Name> or
# controller_manager_msgs/<Name>), keyed by the class name in modbot_msgs.msg.
PUBLISHED_MSG_MD5 = {
    # --- control_msgs/FollowJointTrajectory action ---------------------------
    "FollowJointTrajectoryAction": "bc4f9b743838566551c0390c65f1a248",  # _STM32 FollowJointTrajectoryAction.h
    "FollowJointTrajectoryActionGoal": "cff5c1d533bf2f82dd0138d57f4304bb",  # _STM32 FollowJointTrajectoryActionGoal.h
    "FollowJointTrajectoryActionResult": "c4fb3b000dc9da4fd99699380efcc5d9",  # _STM32 FollowJointTrajectoryActionResult.h
    "FollowJointTrajectoryActionFeedback": "d8920dc4eae9fc107e00999cce4be641",  # _STM32 FollowJointTrajectoryActionFeedback.h
    "FollowJointTrajectoryGoal": "69636787b6ecbde4d61d711979bc7ecb",  # _STM32 FollowJointTrajectoryGoal.h
    "FollowJointTrajectoryResult": "493383b18409bfb604b4e26c676401d2",  # _STM32 FollowJointTrajectoryResult.h
    "FollowJointTrajectoryFeedback": "10817c60c2486ef6b33e97dcd87f4474",  # _STM32 FollowJointTrajectoryFeedback.h
    # --- control_msgs/GripperCommand action ----------------------------------
    "GripperCommandAction": "950b2a6ebe831f5d4f4ceaba3d8be01e",  # _STM32 GripperCommandAction.h
    "GripperCommandActionGoal": "aa581f648a35ed681db2ec0bf7a82bea",  # _STM32 GripperCommandActionGoal.h
    "GripperCommandActionResult": "143702cb2df0f163c5283cedc5efc6b6",  # _STM32 GripperCommandActionResult.h
    "GripperCommandActionFeedback": "653dff30c045f5e6ff3feb3409f4558d",  # _STM32 GripperCommandActionFeedback.h
    "GripperCommandGoal": "86fd82f4ddc48a4cb6856cfa69217e43",  # _STM32 GripperCommandGoal.h
    "GripperCommandResult": "e4cbff56d3562bcf113da5a5adeef91f",  # _STM32 GripperCommandResult.h
    "GripperCommandFeedback": "e4cbff56d3562bcf113da5a5adeef91f",  # _STM32 GripperCommandFeedback.h
    # --- control_msgs messages -----------------------------------------------
    "GripperCommand": "680acaff79486f017132a7f198d40f08",  # _STM32 GripperCommand.h
    "JointTolerance": "f544fe9c16cf04547e135dd6063ff5be",  # _STM32 JointTolerance.h
    "JointControllerState": "987ad85e4756f3aef7f1e5e7fe0595d1",  # _STM32 JointControllerState.h
    "JointTrajectoryControllerState": "10817c60c2486ef6b33e97dcd87f4474",  # _STM32 JointTrajectoryControllerState.h
    # --- controller_manager_msgs messages ------------------------------------
    "ControllerState": "aeb6b261d97793ab74099a3740245272",  # _ARIPS ControllerState.h
    "HardwareInterfaceResources": "f25b55cbf1d1f76e82e5ec9e83f76258",  # _ARIPS HardwareInterfaceResources.h
}

# Published md5sums of service types and of their request/response halves,
# keyed by the class name in modbot_msgs.srv.
PUBLISHED_SRV_MD5 = {
    # --- control_msgs/QueryTrajectoryState -----------------------------------
    "QueryTrajectoryState": "ec93cdecbd8062d761aa52b7c90cd44b",  # _INDEXED gennodejs QueryTrajectoryState.js
    "QueryTrajectoryStateRequest": "556a4fb76023a469987922359d08a844",  # _STM32 QueryTrajectoryState.h
    "QueryTrajectoryStateResponse": "1f1a6554ad060f44d013e71868403c1a",  # _STM32 QueryTrajectoryState.h
    # --- controller_manager_msgs/ListControllers -----------------------------
    "ListControllersRequest": "d41d8cd98f00b204e9800998ecf8427e",  # _ARIPS ListControllers.h
    "ListControllersResponse": "1341feb2e63fa791f855565d0da950d8",  # _ARIPS ListControllers.h
    # --- controller_manager_msgs/ListControllerTypes -------------------------
    "ListControllerTypes": "c1d4cd11aefa9f97ba4aeb5b33987f4e",  # _GYM ListControllerTypes.js (module.exports md5sum)
    "ListControllerTypesRequest": "d41d8cd98f00b204e9800998ecf8427e",  # _ARIPS ListControllerTypes.h
    "ListControllerTypesResponse": "c1d4cd11aefa9f97ba4aeb5b33987f4e",  # _ARIPS ListControllerTypes.h
    # --- controller_manager_msgs/LoadController ------------------------------
    "LoadController": "647e5c54b8d6468952d8d31f1efe96c0",  # _GYM LoadController.js (module.exports md5sum)
    "LoadControllerRequest": "c1f3d28f1b044c871e6eff2e9fc3c667",  # _ARIPS LoadController.h
    "LoadControllerResponse": "6f6da3883749771fac40d6deb24a8c02",  # _ARIPS LoadController.h
    # --- controller_manager_msgs/UnloadController ----------------------------
    "UnloadController": "647e5c54b8d6468952d8d31f1efe96c0",  # _GYM UnloadController.js (module.exports md5sum)
    "UnloadControllerRequest": "c1f3d28f1b044c871e6eff2e9fc3c667",  # _ARIPS_OLD UnloadController.h
    "UnloadControllerResponse": "6f6da3883749771fac40d6deb24a8c02",  # _ARIPS_OLD UnloadController.h
    # --- controller_manager_msgs/SwitchController (Noetic) -------------------
    "SwitchController": "b29a7abc673b2c54c14b54e50f8d06a5",  # _INDEXED gennodejs SwitchController.js
    "SwitchControllerRequest": "36d99a977432b71d4bf16ce5847949d7",  # _INDEXED gennodejs SwitchController.js and rosserial SwitchController.h
    "SwitchControllerResponse": "6f6da3883749771fac40d6deb24a8c02",  # _ARIPS SwitchController.h
}

# md5sum of the *pre-Noetic* controller_manager_msgs/SwitchControllerRequest
# (start_controllers, stop_controllers, strictness only; no start_asap/timeout).
# Published in _ARIPS SwitchController.h.  modbot_msgs must carry the Noetic
# definition, so its request must NOT have this md5sum.
PRE_NOETIC_SWITCH_CONTROLLER_REQUEST_MD5 = "434da54adc434a5af5743ed711fd6ba1"  # _ARIPS SwitchController.h


@pytest.mark.parametrize("name", sorted(PUBLISHED_MSG_MD5))
def test_message_md5_matches_published_original(name):
    cls = getattr(modbot_msg, name)
    assert cls._type == "modbot_msgs/" + name
    assert cls._md5sum == PUBLISHED_MSG_MD5[name]


@pytest.mark.parametrize("name", sorted(PUBLISHED_SRV_MD5))
def test_service_md5_matches_published_original(name):
    cls = getattr(modbot_srv, name)
    assert cls._type == "modbot_msgs/" + name
    assert cls._md5sum == PUBLISHED_SRV_MD5[name]


# modbot's own interfaces (no ROS original to match): the planner's goal message.
OWN_MESSAGES = {"MotionGoal"}


def test_every_generated_message_is_covered():
    """A newly added copy of a ROS definition must also get a published md5 in the table."""
    generated = {
        n for n, c in vars(modbot_msg).items()
        if isinstance(c, type) and issubclass(c, genpy.Message)
    }
    assert generated - OWN_MESSAGES == set(PUBLISHED_MSG_MD5)


def test_switch_controller_is_the_noetic_definition():
    assert SwitchControllerRequest.BEST_EFFORT == 1
    assert SwitchControllerRequest.STRICT == 2
    assert SwitchController._type == "modbot_msgs/SwitchController"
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
