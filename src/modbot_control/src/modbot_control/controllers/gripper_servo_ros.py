"""ROS wiring of the GripperServoController: ``<ns>/command`` (modbot_msgs/GripperServoCommand) →
``command``, each `ServoState` → ``<ns>/state`` (modbot_msgs/GripperServoState, angles in rad,
stamped with the loop's simulated time); a refused command is logged with its reason."""
import math

import rospy

from modbot_control.errors import ControlError
from modbot_msgs.msg import GripperServoCommand, GripperServoState


class GripperServoControllerRos:
    def __init__(self, controller, namespace):
        self.controller = controller
        ns = namespace.rstrip("/")
        self.publisher = rospy.Publisher(ns + "/state", GripperServoState, queue_size=10)
        controller.publisher = self._publish
        self.subscriber = rospy.Subscriber(ns + "/command", GripperServoCommand, self._on_command, queue_size=10)

    def _on_command(self, msg):
        try:
            self.controller.command(msg.position, msg.threshold or None, msg.seq)
        except ControlError as e:
            rospy.logerr("%s", e)

    def _publish(self, s):
        msg = GripperServoState(command_seq=s.command_seq, target=math.radians(s.target),
                                setpoint=math.radians(s.setpoint), position=math.radians(s.angle), load=s.load,
                                threshold=s.threshold, stalled=s.stalled, at_target=s.at_target)
        msg.header.stamp = rospy.Time.from_sec(s.stamp)
        self.publisher.publish(msg)

    def shutdown(self):
        self.controller.publisher = None
        self.subscriber.unregister()
        self.publisher.unregister()
