<?xml version="1.0"?>
<package format="3">
  <name>modbot_gripper</name>
  <version>0.1.0</version>
  <description>Arduino gripper firmware, serial protocol, driver, firmware emulator and GripperCommand action server for modbot.</description>
  <maintainer email="dev@example.com">modbot developers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>catkin</buildtool_depend>
  <exec_depend>control_msgs</exec_depend>
  <exec_depend>modbot_msgs</exec_depend>
  <exec_depend>modbot_description</exec_depend>
  <exec_depend>rospy</exec_depend>
  <exec_depend>actionlib</exec_depend>
  <exec_depend>python3-serial</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
</package>
