"""modbot_kdl: kinematics and dynamics on PyKDL (FK, Jacobian, singularity, IK, RNEA).

This package is laid out and built, but holds no code yet: its issue fills it.
"""
