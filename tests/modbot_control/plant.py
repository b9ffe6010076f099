"""A small test hardware: independent joints with inertia, integrated exactly per period.

Position commands are followed exactly (an ideal servo); velocity commands too; effort commands
accelerate an inertia of 0.01 kg·m². Used to test controller laws without pybullet.
"""
from modbot_control.robot_hw import JointHandle, JointLimits, RobotHW

INERTIA = 0.01


class Plant(RobotHW):
    def __init__(self, names=("joint1", "joint2"), limits=None, interfaces=("position", "velocity", "effort")):
        super().__init__([JointHandle(n, tuple(interfaces), limits or JointLimits(-3.0, 3.0, 2.0, 5.0)) for n in names])
        self.writes = 0

    def _read(self, time, period):
        pass

    def _write(self, time, period):
        self.writes += 1
        for j in self.joints.values():
            if j.active == "position":
                j.velocity = (j.command["position"] - j.position) / period if period > 0 else 0.0
                j.position = j.command["position"]
            elif j.active == "velocity":
                j.velocity = j.command["velocity"]
                j.position += j.velocity * period
            elif j.active == "effort":
                j.effort = j.command["effort"]
                acc = j.effort / INERTIA
                j.position += j.velocity * period + 0.5 * acc * period ** 2
                j.velocity += acc * period
