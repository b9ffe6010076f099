"""modbot_gripper: the gripper module's Arduino link (thesis §5.3.6, §6.3).

Pure Python (no rospy). ``protocol`` holds the framed serial protocol and its spec. ``driver``
holds ``GripperDriver``, the pyserial client for the real Arduino UNO. ``firmware`` is the
firmware's state machine in Python. ``emulator`` serves that state machine on a pty against a
model of the PowerHD 1201MG servo and the four-bar fingers. The Arduino sketch is in
``firmware/gripper/gripper.ino``. Import ``modbot_gripper.emulator.Emulator`` from its module
(it is also run as ``python -m modbot_gripper.emulator``).
"""
from modbot_gripper.errors import GripperError
from modbot_gripper.driver import GripperDriver, GripperState

__all__ = ["GripperError", "GripperDriver", "GripperState"]
