cmake_minimum_required(VERSION 3.14)   # FindPython3's NumPy component
project(modbot_kdl)
find_package(catkin REQUIRED)
catkin_python_setup()
catkin_package()

# modbot_kdl._kdl: RobotModel's KDL solvers over whole arrays (the plain CPython C API with the
# buffer protocol and numpy's C API; see src/_kdl.cpp), built for the interpreter catkin uses.
set(Python3_EXECUTABLE ${PYTHON_EXECUTABLE})
find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module NumPy)
find_package(orocos_kdl REQUIRED)
find_package(Eigen3 REQUIRED)
Python3_add_library(_kdl MODULE WITH_SOABI src/_kdl.cpp)
target_compile_features(_kdl PRIVATE cxx_std_14)
target_compile_options(_kdl PRIVATE -O2 -Wall)
target_include_directories(_kdl SYSTEM PRIVATE ${orocos_kdl_INCLUDE_DIRS} ${EIGEN3_INCLUDE_DIR})
target_link_libraries(_kdl PRIVATE ${orocos_kdl_LIBRARIES} Python3::NumPy)
set_target_properties(_kdl PROPERTIES
  LIBRARY_OUTPUT_DIRECTORY ${CATKIN_DEVEL_PREFIX}/${CATKIN_GLOBAL_PYTHON_DESTINATION}/modbot_kdl)
install(TARGETS _kdl LIBRARY DESTINATION ${CATKIN_PACKAGE_PYTHON_DESTINATION})
