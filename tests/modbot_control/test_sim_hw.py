"""SimHW (thesis §4.3.4, §5.2.1, §7.1.4): pybullet simulates the URDF's masses, the servo modes hold,
drive and release the arm, gravity compensation and the dynamic model (with the rotor armature)
agree with the simulation, objects rest on the ground, the gripper follows its four-bar, and the
/sim services answer on a live ROS graph."""
import json
import math
import subprocess
import sys

import numpy as np
import pybullet
import pytest
from urdf_parser_py.urdf import URDF

from graph_tools import stop
from modbot_control.errors import ControlError
from modbot_control.servo_model import MX64Params
from modbot_control.sim_hw import GRIPPER_JOINT, SimHW
from modbot_description import GripperKinematics, build_urdf, load_config, load_library
from modbot_kdl.model import RobotModel

ARM = ["joint1", "joint2", "joint3"]
POSE = [0.3, -0.6, 0.9]          # gravity loads joints 2 and 3; away from the stretched singularity
PERIOD = 0.001


@pytest.fixture(scope="module")
def urdf():
    return build_urdf(load_config("thesis_3dof"))


@pytest.fixture(scope="module")
def model(urdf):
    return RobotModel.from_urdf(urdf, tip_link="tool0")


@pytest.fixture
def hw(urdf):
    sim = SimHW(urdf)
    yield sim
    sim.close()


def arm_state(hw, field="position"):
    return np.array([getattr(hw.joints[n], field) for n in ARM])


def run(hw, seconds, command=None):
    """The controller manager's cycle: read, update (``command``), write, advance one period."""
    for _ in range(round(seconds / PERIOD)):
        hw.read(hw.sim_time, PERIOD)
        if command is not None:
            command(hw)
        hw.write(hw.sim_time, PERIOD)
        hw.advance(PERIOD)
    hw.read(hw.sim_time, PERIOD)


def start(hw, interfaces, values):
    hw.do_switch(dict(zip(ARM, interfaces)), {})
    for name, interface, value in zip(ARM, interfaces, values):
        hw.joints[name].set_command(interface, value)


def gravity_compensation(model):
    def command(hw):
        for name, tau in zip(ARM, model.gravity(arm_state(hw))):
            hw.joints[name].set_command("effort", tau)
    return command


# loading
def test_simulated_masses_and_inertias_are_the_urdfs(hw, urdf):
    robot = URDF.from_xml_string(urdf)
    massless = set()
    for i in range(pybullet.getNumJoints(hw.body, physicsClientId=hw.client)):
        link = pybullet.getJointInfo(hw.body, i, physicsClientId=hw.client)[12].decode()
        mass, _, principal = pybullet.getDynamicsInfo(hw.body, i, physicsClientId=hw.client)[:3]
        inertial = robot.link_map[link].inertial
        if inertial is None:
            massless.add(link)
            assert mass == 0.0 and tuple(principal) == (0.0, 0.0, 0.0), link     # not pybullet's 1 kg
            continue
        assert mass == pytest.approx(inertial.mass, rel=1e-12), link
        t = inertial.inertia
        tensor = np.array([[t.ixx, t.ixy, t.ixz], [t.ixy, t.iyy, t.iyz], [t.ixz, t.iyz, t.izz]])
        assert sorted(principal) == pytest.approx(sorted(np.linalg.eigvalsh(tensor)), rel=1e-9, abs=1e-15), link
    assert massless == {"tool0", "tcp"}


def test_joints_interfaces_and_limits_come_from_the_urdf(hw, urdf):
    robot = URDF.from_xml_string(urdf)
    assert hw.joint_names == ARM + [GRIPPER_JOINT]
    for name in ARM:
        lim, urdf_lim = hw.joints[name].limits, robot.joint_map[name].limit
        assert (lim.lower, lim.upper, lim.velocity, lim.effort) == (urdf_lim.lower, urdf_lim.upper,
                                                                     urdf_lim.velocity, urdf_lim.effort)
        assert hw.interfaces(name) == ("position", "velocity", "effort")
    grip = hw.joints[GRIPPER_JOINT]
    assert hw.interfaces(GRIPPER_JOINT) == ("position",)
    assert (grip.limits.lower, grip.limits.upper) == pytest.approx((0.0, math.pi))
    assert "velocity interface" in hw.prepare_switch({GRIPPER_JOINT: "velocity"}, {})


def test_a_urdf_without_gripper_has_no_gripper_joint():
    sim = SimHW.from_config("thesis_2dof")
    try:
        assert sim.joint_names == ["joint1", "joint2"]
    finally:
        sim.close()


# the servo modes
def test_position_mode_holds_the_arm_against_gravity(hw, model):
    hw.reset_joints(dict(zip(ARM, POSE)))
    start(hw, ["position"] * 3, POSE)
    run(hw, 1.0)
    q = arm_state(hw)
    assert np.abs(q - POSE).max() < math.radians(2.0)        # the P-only position loop sags a little
    assert np.abs(arm_state(hw, "velocity")).max() < 1e-3
    tau = arm_state(hw, "effort")
    assert abs(model.gravity(q)[1]) > 0.3                   # joint 2 really carries the arm
    assert tau == pytest.approx(model.gravity(q), abs=1e-3)


def test_velocity_mode_reaches_the_commanded_velocity(hw):
    hw.reset_joints(dict(zip(ARM, POSE)))
    start(hw, ["velocity"] * 3, [1.0, 0.0, 0.0])
    run(hw, 1.5)
    assert hw.joints["joint1"].velocity == pytest.approx(1.0, abs=0.02)
    assert hw.joints["joint1"].position - POSE[0] > 1.0


def test_zero_effort_lets_the_arm_fall(hw, model):
    hw.reset_joints(dict(zip(ARM, POSE)))
    start(hw, ["effort"] * 3, [0.0] * 3)
    run(hw, 0.1)                          # below the no-load speed, where back-EMF would brake
    fall = np.linalg.solve(model.mass_matrix(POSE), -model.gravity(POSE))     # initial q̈ under gravity
    dq = arm_state(hw) - POSE
    assert abs(dq[1]) > 0.05
    assert np.sign(dq[1]) == np.sign(fall[1])
    assert arm_state(hw, "effort") == pytest.approx([0.0] * 3, abs=1e-12)


def test_an_inactive_joint_has_its_torque_off(hw, model):
    hw.reset_joints(dict(zip(ARM, POSE)))
    start(hw, ["effort"] * 3, model.gravity(POSE))
    run(hw, 0.1, gravity_compensation(model))
    assert hw.joints["joint2"].position == pytest.approx(POSE[1], abs=1e-6)
    hw.do_switch({}, {"joint2": "effort"})
    run(hw, 0.1, gravity_compensation(model))           # joint 2's stale command is ignored
    assert hw.joints["joint2"].effort == 0.0
    assert abs(hw.joints["joint2"].position - POSE[1]) > 0.02


def test_gravity_compensation_keeps_the_arm_still(hw, model):
    hw.reset_joints(dict(zip(ARM, POSE)))
    start(hw, ["effort"] * 3, model.gravity(POSE))
    run(hw, 1.0, gravity_compensation(model))
    assert arm_state(hw) == pytest.approx(POSE, abs=1e-6)


def test_applied_torques_are_the_model_with_armature(hw, model):
    """Effort mode: τ_servo = RNEA(q, q̇, q̈) + A q̈ at every step, q̈ the step's velocity change."""
    armature = MX64Params.load().armature
    hw.reset_joints(dict(zip(ARM, POSE)))
    torque = model.gravity(POSE) + [0.3, -0.2, 0.1]
    start(hw, ["effort"] * 3, torque)
    log = []
    for _ in range(200):
        hw.read(hw.sim_time, PERIOD)
        log.append((arm_state(hw), arm_state(hw, "velocity"), arm_state(hw, "effort")))
        hw.write(hw.sim_time, PERIOD)
        hw.advance(PERIOD)
    assert np.abs(log[-1][1]).min() > 1.0                   # Coriolis and centrifugal terms are in play
    worst, worst_without = 0.0, 0.0
    for (q, qd, _), (_, qd_next, tau) in zip(log[:-1], log[1:]):
        qdd = (qd_next - qd) / PERIOD
        assert tau == pytest.approx(torque, abs=1e-9)       # current mode applies the commanded torque
        worst = max(worst, np.abs(model.rnea(q, qd, qdd) + armature * qdd - tau).max())
        worst_without = max(worst_without, np.abs(model.rnea(q, qd, qdd) - tau).max())
    assert worst < 1e-4
    assert worst_without > 100 * worst                      # the armature is really simulated


# stepping
def test_advance_steps_whole_physics_steps(hw):
    hw.advance(0.005)
    assert hw.sim_time == pytest.approx(0.005)
    for bad in (0.0, -0.001, 0.0015, float("nan")):
        with pytest.raises(ControlError, match="multiple of the physics step"):
            hw.advance(bad)
    assert hw.sim_time == pytest.approx(0.005)


# objects
def test_a_box_settles_on_the_ground(hw):
    hw.spawn("box", "box", [0.04, 0.06, 0.05], ((-0.5, -0.5, 0.2), (0.0, 0.0, 0.0, 1.0)), mass=0.2, friction=0.8)
    hw.spawn("can", "cylinder", [0.03, 0.1], ((-0.5, 0.5, 0.2), (0.0, 0.0, 0.0, 1.0)), mass=0.1)
    assert hw.objects == ["box", "can"]
    hw.advance(1.0)
    (x, y, z), orientation = hw.get_pose("box")
    assert (x, y) == pytest.approx((-0.5, -0.5), abs=1e-3)
    assert z == pytest.approx(0.025, abs=1e-3)
    assert np.abs(orientation[:3]).max() < 1e-3
    assert hw.get_pose("can")[0][2] == pytest.approx(0.05, abs=1e-3)
    hw.remove("box")
    assert hw.objects == ["can"]
    with pytest.raises(ControlError, match="no object named 'box'.*objects: can"):
        hw.get_pose("box")


def test_a_resting_object_comes_to_rest_exactly_and_wakes_when_something_hits_it(hw):
    """Bullet's deactivation: without it a resting box creeps on (the solver's compliance), and a
    later action would meet it elsewhere (issue 18)."""
    hw.spawn("box", "box", [0.04, 0.06, 0.05], ((-0.5, -0.5, 0.026), (0.0, 0.0, 0.0, 1.0)), mass=0.2)
    hw.advance(3.0)
    rest = hw.get_pose("box")
    hw.advance(1.0)
    assert hw.get_pose("box") == rest
    hw.spawn("ball", "sphere", 0.02, ((-0.49, -0.5, 0.1), (0, 0, 0, 1)), mass=0.5)
    hw.advance(0.5)
    assert hw.get_pose("box") != rest


@pytest.mark.parametrize("kwargs, message", [
    (dict(shape="cone"), "unknown shape 'cone'; allowed: box, cylinder, sphere"),
    (dict(size=[0.1, 0.1]), "a box needs size = x y z edge lengths"),
    (dict(size=[0.1, -0.1, 0.1]), "3 positive numbers"),
    (dict(shape="sphere", size=[0.1, 0.2]), "a sphere needs size = radius"),
    (dict(mass=-1.0), "mass must be a finite number ≥ 0 kg"),
    (dict(mass=float("nan")), "mass must be"),
    (dict(friction=-0.1), "friction must be a finite number ≥ 0"),
    (dict(pose=((0, 0), (0, 0, 0, 1))), "pose must be"),
    (dict(pose=((0, 0, 0.1), (0, 0, 0, 0))), "quaternion is zero"),
    (dict(name=""), "non-empty name"),
])
def test_bad_spawns_are_refused(hw, kwargs, message):
    args = dict(name="obj", shape="box", size=[0.1, 0.1, 0.1], pose=((0, 0, 0.5), (0, 0, 0, 1)), mass=0.1)
    args.update(kwargs)
    with pytest.raises(ControlError, match=message.replace("(", r"\(")):
        hw.spawn(**args)
    assert hw.objects == []


def test_duplicate_and_unknown_names_are_refused(hw):
    hw.spawn("ball", "sphere", 0.02, ((0.5, 0.5, 0.1), (0, 0, 0, 1)), mass=0.05)
    with pytest.raises(ControlError, match="'ball' exists already"):
        hw.spawn("ball", "sphere", 0.02, ((0.5, 0.5, 0.3), (0, 0, 0, 1)), mass=0.05)
    with pytest.raises(ControlError, match="no object named 'cube'"):
        hw.remove("cube")


# the gripper
def test_the_fingers_follow_the_four_bar(hw, model):
    kinematics = GripperKinematics(load_library().gripper.fourbar)
    start(hw, ["effort"] * 3, model.gravity([0.0] * 3))
    hw.do_switch({GRIPPER_JOINT: "position"}, {})
    hw.joints[GRIPPER_JOINT].set_command("position", math.radians(90.0))
    run(hw, 0.3, gravity_compensation(model))
    grip = hw.joints[GRIPPER_JOINT]
    assert math.degrees(grip.position) == pytest.approx(90.0, abs=0.1)
    assert abs(grip.effort) < 0.02 * load_library().gripper.servo["stall_torque"]
    for joint, angle in kinematics.joint_angles(90.0).items():
        index = hw._joint_index[joint]
        assert pybullet.getJointState(hw.body, index, physicsClientId=hw.client)[0] == pytest.approx(angle, abs=1e-3)


def test_a_grasped_block_stops_the_fingers_and_loads_the_servo(hw, model):
    kinematics = GripperKinematics(load_library().gripper.fourbar)
    stall = load_library().gripper.servo["stall_torque"]
    position, orientation = pybullet.getLinkState(hw.body, hw._joint_index["gripper_mount"],
                                                  physicsClientId=hw.client)[4:6]
    R = np.array(pybullet.getMatrixFromQuaternion(orientation)).reshape(3, 3)
    centre = np.array(position) + R @ np.mean(kinematics.fingertips(120.0), axis=0)
    size = np.abs(R) @ [kinematics.opening(120.0), 0.03, 0.01]        # as wide as the fingertips at 120°
    hw.spawn("block", "box", size.tolist(), (centre.tolist(), (0, 0, 0, 1)), mass=0.0)
    start(hw, ["effort"] * 3, model.gravity([0.0] * 3))
    hw.do_switch({GRIPPER_JOINT: "position"}, {})
    hw.joints[GRIPPER_JOINT].set_command("position", math.pi)
    run(hw, 0.08, gravity_compensation(model))
    grip = hw.joints[GRIPPER_JOINT]
    assert math.degrees(grip.position) < 120.0                         # blocked, far from the 180° asked
    assert 0.5 * stall < grip.effort <= stall


def test_one_servo_drives_both_fingers_so_an_off_centre_block_stops_both(hw, model):
    """The fingers are coupled (§2.1.3): the finger that meets a block first stops the other one too."""
    kinematics = GripperKinematics(load_library().gripper.fourbar)
    position, orientation = pybullet.getLinkState(hw.body, hw._joint_index["gripper_mount"],
                                                  physicsClientId=hw.client)[4:6]
    R = np.array(pybullet.getMatrixFromQuaternion(orientation)).reshape(3, 3)
    centre = np.array(position) + R @ (np.mean(kinematics.fingertips(120.0), axis=0) + [0.004, 0.0, 0.0])
    size = np.abs(R) @ [kinematics.opening(120.0), 0.03, 0.01]
    hw.spawn("block", "box", size.tolist(), (centre.tolist(), (0, 0, 0, 1)), mass=0.0)
    start(hw, ["effort"] * 3, model.gravity([0.0] * 3))
    hw.do_switch({GRIPPER_JOINT: "position"}, {})
    hw.joints[GRIPPER_JOINT].set_command("position", math.pi)
    run(hw, 0.1, gravity_compensation(model))
    left, right = (pybullet.getJointState(hw.body, hw._joint_index[j], physicsClientId=hw.client)[0]
                   for j in ("base_ll2_joint", "base_rl2_joint"))
    assert math.degrees(hw.joints[GRIPPER_JOINT].position) < 120.0
    assert left == pytest.approx(right, abs=0.01)      # uncoupled, the far finger closes 0.07 rad further


# the ROS services
SERVER = """
import rospy
from modbot_control.sim_hw import SimHW
from modbot_control.manager import ControllerManager
from modbot_control.sim_ros import SimRos
rospy.init_node("sim")
hw = SimHW.from_config("thesis_3dof")
manager = ControllerManager(hw, lambda name: None, period=0.01)
ros = SimRos(manager)
while not rospy.is_shutdown():           # the loop makes the services' requests between cycles
    manager.cycle(hw.sim_time, 0.01)
    hw.advance(0.01)
    rospy.sleep(0.001)
"""

CLIENT = """
import json, rospy
from geometry_msgs.msg import Pose
from modbot_control.sim_ros import GetObjectPose, RemoveObject, SpawnObject
rospy.init_node("client")
for name in ("spawn", "remove", "get_pose"):
    rospy.wait_for_service("/sim/" + name, timeout=30)
spawn = rospy.ServiceProxy("/sim/spawn", SpawnObject)
remove = rospy.ServiceProxy("/sim/remove", RemoveObject)
get_pose = rospy.ServiceProxy("/sim/get_pose", GetObjectPose)
pose = Pose()
pose.position.x, pose.position.y, pose.position.z = -0.5, -0.5, 0.1
out = {"spawn": spawn(name="box", shape="box", size=[0.04, 0.04, 0.04], pose=pose, mass=0.1, friction=0.5).success,
       "again": spawn(name="box", shape="box", size=[0.04, 0.04, 0.04], pose=pose, mass=0.1, friction=0.5).message}
spawned = get_pose(name="box").pose.header.stamp.to_sec()
while True:                               # one simulated second to fall 8 cm and settle
    res = get_pose(name="box")
    if res.pose.header.stamp.to_sec() > spawned + 1.0:
        break
    rospy.sleep(0.05)
out["z"], out["frame"] = res.pose.pose.position.z, res.pose.header.frame_id
out["remove"] = remove(name="box").success
out["gone"] = get_pose(name="box").message
print(json.dumps(out))
"""


def test_sim_services_on_a_live_graph(ros_master):
    server = subprocess.Popen([sys.executable, "-c", SERVER], env=ros_master,
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        client = subprocess.run([sys.executable, "-c", CLIENT], env=ros_master, capture_output=True,
                                text=True, timeout=60)
        assert client.returncode == 0, client.stderr
        out = json.loads(client.stdout.strip().splitlines()[-1])
    finally:
        stop(server)
    assert out["spawn"] is True
    assert "exists already" in out["again"]
    assert out["z"] == pytest.approx(0.02, abs=1e-3)
    assert out["frame"] == "base_link"
    assert out["remove"] is True
    assert "no object named 'box'" in out["gone"]
