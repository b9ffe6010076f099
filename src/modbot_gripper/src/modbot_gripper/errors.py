"""The one error type of modbot_gripper."""


class GripperError(Exception):
    """The gripper cannot do what was asked: a bad command, a missing port, a silent or broken link.

    The message is meant for the user as it is: it names the port, what was sent and what was not
    received within how long.
    """
