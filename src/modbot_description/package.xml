<?xml version="1.0"?>
<package format="3">
  <name>modbot_description</name>
  <version>0.1.0</version>
  <description>Module library (active, base, gripper), robot configurations, URDF builder, DH extraction and allowed-collision-matrix generator for modbot modular manipulators.</description>
  <maintainer email="dev@example.com">modbot developers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>catkin</buildtool_depend>
  <exec_depend>rospy</exec_depend>
</package>
