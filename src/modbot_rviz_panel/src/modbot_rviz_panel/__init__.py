"""modbot_rviz_panel: the operator panel (jog, teach, program).

This package is laid out and built, but holds no code yet: its issue fills it.
"""
