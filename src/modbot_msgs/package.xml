<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>modbot_msgs</name>
  <version>0.1.0</version>
  <description>
    Message, service and action definitions for the modbot modular arm.
    The control interfaces are verbatim copies of control_msgs 1.5.x and
    controller_manager_msgs (ros_control noetic-devel), so they are
    wire-compatible (identical md5sums) with the original ROS 1 types.
  </description>
  <maintainer email="dev@example.com">modbot developers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>catkin</buildtool_depend>

  <build_depend>message_generation</build_depend>

  <depend>std_msgs</depend>
  <depend>actionlib_msgs</depend>
  <depend>trajectory_msgs</depend>
  <depend>geometry_msgs</depend>

  <exec_depend>message_runtime</exec_depend>
</package>
