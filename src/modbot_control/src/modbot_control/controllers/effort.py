"""The effort controllers (thesis §5.3.2): single-joint SISO controllers that command a torque
through the joint's ``effort`` interface, as ros_controllers' effort_controllers.

- ``JointPositionController``: PID on the position error (thesis §5.2.3), with the velocity error
  (desired velocity, default 0, minus measured) as the error rate;
- ``JointVelocityController``: PID on the velocity error, its rate by finite difference of the
  measured velocity;
- ``JointEffortController``: forwards the commanded torque (the thesis speaks of a PID on the
  torque error; like ros_controllers' we leave the torque loop to the actuator).

Parameters (under ``/<name>/``): ``joint``; ``pid/{p, i, d, i_clamp, antiwindup}`` (not for the
effort controller; see ``pid.Pid``); ``state_publish_rate`` (Hz, default 50) for ``~state``.

Where ros_controllers differs: its position/velocity controllers take the D term on the finite
difference of the error (a kick when the set point steps, and on the first cycle after a reset);
here it acts on the measured motion only. Set points are clamped to the URDF limits (position to
[lower, upper], velocity and effort to ±limit); a joint whose limits are both infinite is
continuous and its position error is the shortest angular distance. On start the position
controller holds the measured position, the velocity controller commands 0 and the effort
controller the measured effort (ros_controllers commands 0, which lets a loaded link drop).
"""
import math
from dataclasses import dataclass

from modbot_control.controller import Controller
from modbot_control.controllers.joint_state import Throttle, publish_rate
from modbot_control.controllers.pid import Pid
from modbot_control.errors import ControlError

ROS_ADAPTER = "modbot_control.controllers.effort_ros:EffortControllerRos"


@dataclass
class JointControllerStateSnapshot:
    """One ``JointControllerState`` message (control_msgs 1.5 fields); SI units, stamp in s."""

    stamp: float
    set_point: float
    process_value: float
    process_value_dot: float
    error: float
    time_step: float
    command: float
    p: float = 0.0
    i: float = 0.0
    d: float = 0.0
    i_clamp: float = 0.0
    antiwindup: bool = False


def shortest_angular_distance(from_angle, to_angle):
    """The signed angle in [−π, π) that turns ``from_angle`` into ``to_angle`` (as ``angles``)."""
    return (to_angle - from_angle + math.pi) % (2.0 * math.pi) - math.pi


def _finite(value, what):
    value = float(value)
    if not math.isfinite(value):
        raise ControlError(f"{what} {value} rejected: not a finite number")
    return value


class _EffortController(Controller):
    """One joint on its effort interface; ``set_command`` from any thread, state to ``publisher``."""

    ros_adapter = ROS_ADAPTER
    has_pid = True

    def __init__(self, name, hw, params, context=None):
        super().__init__(name, hw, params, context)
        joints = self.joint_list("joint")
        if len(joints) != 1:
            raise ControlError(f"controller '{name}': '/{name}/joint' must name one joint, not {joints}")
        self.joint = joints[0]
        if "effort" not in hw.interfaces(self.joint):
            raise ControlError(f"controller '{name}': joint '{self.joint}' has no effort interface "
                               f"(it offers {', '.join(hw.interfaces(self.joint))})")
        self.handle = hw.joints[self.joint]
        self.claims = {self.joint: "effort"}
        self.pid = Pid.from_params(self.param("pid", {}), f"/{name}/pid") if self.has_pid else None
        self.throttle = Throttle(publish_rate(self, "state_publish_rate", 50.0))
        self.publisher = None              # callable(JointControllerStateSnapshot), or None
        self.state = None                  # the last cycle's JointControllerStateSnapshot

    def starting(self, time):
        if self.pid is not None:
            self.pid.reset()
        self.throttle.reset()

    def _finish(self, time, period, set_point, process_value_dot, error, command):
        """Command the joint and record (and at the state rate publish) this cycle's state."""
        self.handle.set_command("effort", command)
        gains = {}
        if self.pid is not None:
            gains = dict(p=self.pid.p, i=self.pid.i, d=self.pid.d, i_clamp=self.pid.i_clamp_max,
                         antiwindup=self.pid.antiwindup)
        self.state = JointControllerStateSnapshot(
            stamp=time, set_point=set_point, process_value=self._process_value(),
            process_value_dot=process_value_dot, error=error, time_step=period, command=command, **gains)
        if self.publisher is not None and self.throttle.due(time):
            self.publisher(self.state)


class JointPositionController(_EffortController):
    """PID from a position set point (rad) to the joint's torque (N·m)."""

    type_name = "effort_controllers/JointPositionController"

    def __init__(self, name, hw, params, context=None):
        super().__init__(name, hw, params, context)
        limits = self.handle.limits
        self.continuous = math.isinf(limits.lower) and math.isinf(limits.upper)
        self._command = (self._clamp(self.handle.position), 0.0)

    def _clamp(self, position):
        return min(max(position, self.handle.limits.lower), self.handle.limits.upper)

    def set_command(self, position, velocity=0.0):
        """New set point: ``position`` (rad, clamped to the limits) and desired velocity (rad/s)."""
        self._command = (self._clamp(_finite(position, "position command")),
                         _finite(velocity, "velocity command"))

    def starting(self, time):
        super().starting(time)
        self.set_command(self.handle.position)

    def _process_value(self):
        return self.handle.position

    def update(self, time, period):
        position, velocity = self._command
        if self.continuous:
            error = shortest_angular_distance(self.handle.position, position)
        else:
            error = position - self.handle.position
        command = self.pid.compute(error, velocity - self.handle.velocity, period)
        self._finish(time, period, position, self.handle.velocity, error, command)


class JointVelocityController(_EffortController):
    """PID from a velocity set point (rad/s) to the joint's torque (N·m)."""

    type_name = "effort_controllers/JointVelocityController"

    def __init__(self, name, hw, params, context=None):
        super().__init__(name, hw, params, context)
        self._command = 0.0
        self._last_velocity = self.handle.velocity

    def set_command(self, velocity):
        """New set point (rad/s, clamped to ± the velocity limit)."""
        limit = self.handle.limits.velocity
        self._command = min(max(_finite(velocity, "velocity command"), -limit), limit)

    def starting(self, time):
        super().starting(time)
        self._command = 0.0
        self._last_velocity = self.handle.velocity

    def _process_value(self):
        return self.handle.velocity

    def update(self, time, period):
        set_point, velocity = self._command, self.handle.velocity
        acceleration = (velocity - self._last_velocity) / period if period > 0.0 else 0.0
        self._last_velocity = velocity
        error = set_point - velocity
        command = self.pid.compute(error, -acceleration, period)
        self._finish(time, period, set_point, acceleration, error, command)


class JointEffortController(_EffortController):
    """Forwards a torque set point (N·m) to the joint (no control law)."""

    type_name = "effort_controllers/JointEffortController"
    has_pid = False

    def __init__(self, name, hw, params, context=None):
        super().__init__(name, hw, params, context)
        self._command = 0.0

    def set_command(self, effort):
        """New torque (N·m, clamped to ± the effort limit)."""
        limit = self.handle.limits.effort
        self._command = min(max(_finite(effort, "effort command"), -limit), limit)

    def starting(self, time):
        super().starting(time)
        self.set_command(self.handle.effort)

    def _process_value(self):
        return self.handle.effort

    def update(self, time, period):
        effort = self._command
        self._finish(time, period, effort, 0.0, effort - self.handle.effort, effort)
