"""The group position controller (thesis §5.3.1): no control law; it forwards position set points
to the joints' ``position`` interfaces and the servos' own controllers do the rest, as
ros_controllers' position_controllers/JointGroupPositionController.

Parameter ``joints`` (under ``/<name>/``). A command is one position (rad) per joint, in that
order; a command of the wrong length or with a non-finite value is rejected as a whole with the
reason (ros_controllers logs "Dimension of command … does not match") and the last one stays in
force. On start it holds the measured positions. The hardware saturates the commands to the URDF
limits (``RobotHW.enforce_limits``).
"""
import math

from modbot_control.controller import Controller
from modbot_control.errors import ControlError


class JointGroupPositionController(Controller):
    """Forwards ``set_command([q1, …])`` (rad) to the position interfaces of ``joints``."""

    type_name = "modbot_control/JointGroupPositionController"
    ros_adapter = "modbot_control.controllers.forward_ros:JointGroupPositionControllerRos"

    def __init__(self, name, hw, params, context=None):
        super().__init__(name, hw, params, context)
        self.joints = self.joint_list("joints")
        lacking = [j for j in self.joints if "position" not in hw.interfaces(j)]
        if lacking:
            raise ControlError(f"controller '{name}': joint(s) {', '.join(lacking)} have no position interface")
        self.claims = {j: "position" for j in self.joints}
        self._command = tuple(hw.joints[j].position for j in self.joints)

    def set_command(self, positions):
        """New set points, one per joint (rad); a ControlError says why a command is rejected."""
        positions = tuple(float(q) for q in positions)
        if len(positions) != len(self.joints):
            raise ControlError(f"controller '{self.name}': command has {len(positions)} value(s) but the "
                               f"controller has {len(self.joints)} joint(s) ({', '.join(self.joints)}); "
                               "not executing")
        bad = [j for j, q in zip(self.joints, positions) if not math.isfinite(q)]
        if bad:
            raise ControlError(f"controller '{self.name}': command for {', '.join(bad)} is not finite; not executing")
        self._command = positions

    def starting(self, time):
        self._command = tuple(self.hw.joints[j].position for j in self.joints)

    def update(self, time, period):
        for joint, position in zip(self.joints, self._command):
            self.hw.joints[joint].set_command("position", position)
