"""modbot_kdl: kinematics and dynamics of modbot arms (thesis chapter 3) on Orocos KDL.

Python on PyKDL and numpy (no rospy), the solvers called through one compiled module over the
same KDL library (``modbot_kdl._kdl``). ``RobotModel`` turns any serial URDF into a KDL chain and
gives FK, the geometric Jacobian, singularity measures, RNEA and M, C, G.
"""
from modbot_kdl.errors import ModelError
from modbot_kdl.model import RobotModel

__all__ = ["ModelError", "RobotModel"]
