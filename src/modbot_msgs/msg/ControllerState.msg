# From controller_manager_msgs 0.19.x/0.20.x (ros_control, noetic-devel, BSD), msg/ControllerState.msg: fields and constants as in the original (same md5sum); comments as in its ROS 1 text.
string name
string state
string type
HardwareInterfaceResources[] claimed_resources
