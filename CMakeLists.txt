# Catkin top level of the modbot workspace. The repository root is the workspace;
# the packages live in src/. This is catkin's toplevel.cmake reduced to what Debian's
# catkin needs (catkin is found under /usr, never inside the workspace).
cmake_minimum_required(VERSION 3.0.2)
project(modbot_workspace)
set(CATKIN_TOPLEVEL TRUE)
set(CATKIN_TOPLEVEL_FIND_PACKAGE TRUE)
find_package(catkin REQUIRED NO_POLICY_SCOPE)
unset(CATKIN_TOPLEVEL_FIND_PACKAGE)
catkin_workspace()
