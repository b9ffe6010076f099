"""ROS wiring of the JointGroupPositionController: ``<ns>/command`` (std_msgs/Float64MultiArray,
one position per joint) → ``set_command``; a rejected command is logged with its reason."""
import rospy
from std_msgs.msg import Float64MultiArray

from modbot_control.errors import ControlError


class JointGroupPositionControllerRos:
    def __init__(self, controller, namespace):
        self.controller = controller
        self.subscriber = rospy.Subscriber(namespace.rstrip("/") + "/command", Float64MultiArray,
                                           self._on_command, queue_size=1)

    def _on_command(self, msg):
        try:
            self.controller.set_command(msg.data)
        except ControlError as e:
            rospy.logerr("%s", e)

    def shutdown(self):
        self.subscriber.unregister()
