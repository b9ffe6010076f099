<?xml version="1.0"?>
<package format="3">
  <name>modbot_kdl</name>
  <version>0.1.0</version>
  <description>Kinematics and dynamics of modbot arms on Orocos KDL (PyKDL): FK, Jacobian, singularity, IK, RNEA, trajectories.</description>
  <maintainer email="dev@example.com">modbot developers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>catkin</buildtool_depend>
  <!-- modbot_kdl._kdl, the compiled solvers (src/_kdl.cpp) -->
  <build_depend>liborocos-kdl-dev</build_depend>
  <build_depend>libeigen3-dev</build_depend>
  <build_depend>python3-dev</build_depend>
  <build_depend>python3-numpy</build_depend>
  <exec_depend>modbot_description</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
</package>
