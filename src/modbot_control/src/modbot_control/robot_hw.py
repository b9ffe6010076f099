"""The hardware abstraction (thesis §5.3, ros_control's RobotHW): joints, interfaces, limits.

A ``RobotHW`` owns one ``JointHandle`` per joint: the state that ``read`` fills (position rad,
velocity rad/s, effort N·m) and a command per command interface (``position``, ``velocity``,
``effort``). Each joint has one *active* interface — the one the hardware executes — chosen by
``do_switch`` when controllers start and stop. Before every ``write`` the commands are saturated
to the joint limits of the URDF (``enforce_limits``), so no controller can command past them.

Hardware whose mode change needs preparation (a DYNAMIXEL's operating mode lives in EEPROM and is
written with torque off) overrides ``prepare_switch`` to accept or refuse a switch with a reason.
"""
import abc
import math
from dataclasses import dataclass, field
from typing import Dict, Optional, Tuple

INTERFACES = ("position", "velocity", "effort")


@dataclass
class JointLimits:
    lower: float = -math.inf
    upper: float = math.inf
    velocity: float = math.inf
    effort: float = math.inf


@dataclass
class JointHandle:
    name: str
    interfaces: Tuple[str, ...]
    limits: JointLimits
    position: float = 0.0
    velocity: float = 0.0
    effort: float = 0.0
    command: Dict[str, float] = field(default_factory=dict)
    active: Optional[str] = None          # the interface the hardware executes
    saturated: Optional[float] = None     # last velocity-limited position command (None: restart from measured)

    def set_command(self, interface, value):
        self.command[interface] = float(value)


class RobotHW(abc.ABC):
    """Base class: subclasses implement ``_read``/``_write`` and may refine the switch hooks."""

    def __init__(self, joints):
        self.joints = {j.name: j for j in joints}

    @property
    def joint_names(self):
        return list(self.joints)

    def interfaces(self, joint):
        """Command interfaces this hardware offers for a joint."""
        return self.joints[joint].interfaces

    # the control loop
    def read(self, time, period):
        self._read(time, period)

    def write(self, time, period):
        self.enforce_limits(period)
        self._write(time, period)

    @abc.abstractmethod
    def _read(self, time, period):
        """Fill every joint's position, velocity and effort from the device."""

    @abc.abstractmethod
    def _write(self, time, period):
        """Send every joint's active command to the device."""

    def enforce_limits(self, period):
        """Saturate each active command: position to [lower, upper] and to what the velocity limit
        allows in one period from the previous saturated command (as ros_control's
        PositionJointSaturationHandle; from the measured position when the interface starts —
        clamping around the measurement instead would let a sagging joint drag its command down);
        velocity to ±limit; effort to ±limit."""
        for j in self.joints.values():
            if j.active is None or j.active not in j.command:
                continue
            value, lim = j.command[j.active], j.limits
            if j.active == "position":
                if period > 0 and math.isfinite(lim.velocity):
                    step = lim.velocity * period
                    ref = j.position if j.saturated is None else j.saturated
                    value = min(max(value, ref - step), ref + step)
                value = min(max(value, lim.lower), lim.upper)
                j.saturated = value
            elif j.active == "velocity":
                value = min(max(value, -lim.velocity), lim.velocity)
                if j.position >= lim.upper:
                    value = min(value, 0.0)
                if j.position <= lim.lower:
                    value = max(value, 0.0)
            else:
                value = min(max(value, -lim.effort), lim.effort)
            j.command[j.active] = value

    # controller switching
    def prepare_switch(self, start, stop):
        """Accept (``None``) or refuse (a reason) a switch: ``start``/``stop`` map joint → interface."""
        for joint, interface in start.items():
            if joint not in self.joints:
                return f"hardware has no joint '{joint}'"
            if interface not in self.joints[joint].interfaces:
                return (f"joint '{joint}' offers {', '.join(self.joints[joint].interfaces)}, "
                        f"not the {interface} interface")
        return None

    def do_switch(self, start, stop):
        """Make the new interfaces active (called between two cycles, after prepare_switch)."""
        for joint in stop:
            self.joints[joint].active = None
        for joint, interface in start.items():
            self.joints[joint].active = interface
            self.joints[joint].saturated = None
