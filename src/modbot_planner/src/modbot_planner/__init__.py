"""modbot_planner: OMPL motion planning, collision checking, time parameterization.

This package is laid out and built, but holds no code yet: its issue fills it.
"""
