<?xml version="1.0"?>
<package format="3">
  <name>modbot_planner</name>
  <version>0.1.0</version>
  <description>OMPL RRT* motion planning, collision checking, time parameterization, PTP and LIN motions for modbot.</description>
  <maintainer email="dev@example.com">modbot developers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>catkin</buildtool_depend>
  <build_depend>pybind11-dev</build_depend>  <!-- the compiled box bounds, modbot_planner._boxes -->
  <build_depend>python3-dev</build_depend>
  <exec_depend>modbot_kdl</exec_depend>
  <exec_depend>modbot_program</exec_depend>
  <exec_depend>rospy</exec_depend>
  <exec_depend>actionlib</exec_depend>
  <exec_depend>modbot_description</exec_depend>
  <exec_depend>modbot_msgs</exec_depend>
  <exec_depend>control_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
</package>
