"""Which RobotHW to run: ``sim`` (pybullet, SimHW) or ``dynamixel`` (the servo bus, DynamixelHW)."""
from modbot_control.errors import ControlError

KINDS = ("sim", "dynamixel")


def make_hardware(kind, robot_description, options=None):
    """A RobotHW of the given kind for a URDF; ``options`` are the node's hardware parameters."""
    options = dict(options or {})
    if kind == "sim":
        from modbot_control.sim_hw import SimHW
        return SimHW(robot_description, **options)
    if kind == "dynamixel":
        from modbot_control.dxl.hw import DynamixelHW
        return DynamixelHW.from_config(robot_description, **options)
    raise ControlError(f"unknown hardware '{kind}'; allowed: {', '.join(KINDS)}")
