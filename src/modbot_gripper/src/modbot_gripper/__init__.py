"""modbot_gripper: gripper firmware protocol, driver, emulator and action server.

This package is laid out and built, but holds no code yet: its issue fills it.
"""
