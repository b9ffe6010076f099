"""modbot_control: hardware abstraction, simulation, controller manager and controllers.

This package is laid out and built, but holds no code yet: its issue fills it.
"""
