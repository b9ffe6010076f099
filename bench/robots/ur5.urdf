<?xml version="1.0"?>
<!--
  UR5, kinematics only, written from the published standard (Denavit-Hartenberg) parameters:

    i   d_i [m]     a_i [m]     alpha_i [rad]
    1   0.089159    0           pi/2
    2   0           -0.425      0
    3   0           -0.39225    0
    4   0.10915     0           pi/2
    5   0.09465     0           -pi/2
    6   0.0823      0           0

  Source: Universal Robots, "DH parameters for calculations of kinematics and dynamics"
  (universal-robots.com/articles/ur/application-installation/dh-parameters-for-calculations-of-kinematics-and-dynamics/),
  the same numbers as ur_description's ur5 (kinematics of the CB3 UR5). Joint limits +-2 pi as in
  ur_description (limited:=false); velocity/effort limits from ur_description (150 / 28 Nm,
  3.15 / 3.2 rad/s).

  Frame i-1 of standard DH is link i-1; joint i turns about its z axis, and the fixed part of
  row i, Tz(d_i) Tx(a_i) Rx(alpha_i), is the origin of joint i+1 (xyz = "a_i 0 d_i",
  rpy = "alpha_i 0 0"). tool0 is DH frame 6. So FK(q) = prod_i Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i)
  exactly (tests/modbot_kdl/test_ik.py checks it). This is not ur_description's frame layout
  (its link frames differ by constant rotations); the tool0 pose in base_link is the DH one.
  No inertials: the IK benchmark (bench/ik_bench.py) needs kinematics only.
-->
<robot name="ur5">
  <link name="base_link"/>
  <link name="shoulder_link"/>
  <link name="upper_arm_link"/>
  <link name="forearm_link"/>
  <link name="wrist_1_link"/>
  <link name="wrist_2_link"/>
  <link name="wrist_3_link"/>
  <link name="tool0"/>

  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link"/>
    <child link="shoulder_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150.0" velocity="3.15"/>
  </joint>
  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/>
    <child link="upper_arm_link"/>
    <origin xyz="0 0 0.089159" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150.0" velocity="3.15"/>
  </joint>
  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/>
    <child link="forearm_link"/>
    <origin xyz="-0.425 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150.0" velocity="3.15"/>
  </joint>
  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/>
    <child link="wrist_1_link"/>
    <origin xyz="-0.39225 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28.0" velocity="3.2"/>
  </joint>
  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/>
    <child link="wrist_2_link"/>
    <origin xyz="0 0 0.10915" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28.0" velocity="3.2"/>
  </joint>
  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/>
    <child link="wrist_3_link"/>
    <origin xyz="0 0 0.09465" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28.0" velocity="3.2"/>
  </joint>
  <joint name="wrist_3_link-tool0_fixed_joint" type="fixed">
    <parent link="wrist_3_link"/>
    <child link="tool0"/>
    <origin xyz="0 0 0.0823" rpy="0 0 0"/>
  </joint>
</robot>
