cmake_minimum_required(VERSION 3.0.2)
project(modbot_planner)
find_package(catkin REQUIRED)
catkin_python_setup()
catkin_package()

# modbot_planner._boxes: the compiled box bounds (src/boxes_kernel.cpp, used by boxes.py), built
# next to the devel space's __init__ shim so `import modbot_planner._boxes` finds it.
find_package(pybind11 REQUIRED)
pybind11_add_module(_boxes src/boxes_kernel.cpp)
target_compile_options(_boxes PRIVATE -O2 -Wall -Wextra)
set_target_properties(_boxes PROPERTIES
  LIBRARY_OUTPUT_DIRECTORY ${CATKIN_DEVEL_PREFIX}/${CATKIN_GLOBAL_PYTHON_DESTINATION}/modbot_planner)
install(TARGETS _boxes LIBRARY DESTINATION ${CATKIN_PACKAGE_PYTHON_DESTINATION})
