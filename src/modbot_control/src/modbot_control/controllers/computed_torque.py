"""The computed torque controller (thesis §5.2.5, §5.3.4): a joint trajectory controller with the
MIMO law of eq. 5.23,

    τ = M(q) (q̈d + Kp e + Kd ė) + C(q, q̇) q̇ + G(q),

evaluated as one recursive Newton-Euler call ``rnea(q, q̇, q̈d + Kp e + Kd ė)`` on the KDL model of
the URDF (modbot_kdl), plus the servos' reflected rotor inertia (``armature``, the hardware's) times
the same acceleration. Gains come from the natural frequency ωn and damping ζ of the closed-loop
error dynamics ë + Kd ė + Kp e = 0 (eqs. 5.24-5.29): Kp = ωn², Kd = 2ζωn, ζ = 1 by default (critical
damping, no overshoot), per joint or for all. Same ROS API as the joint trajectory controller.

Optional integral action (not in the thesis; ``ki`` = 0 by default, the law above): the servos'
friction leaves eq. 5.23 a steady error e = f/(M Kp) at rest, which an integral removes:

    q̈ref = q̈d + Kp e + Kd ė + Ki ∫e dt,    |Ki ∫e dt| ≤ i_clamp (anti-windup: the integral stops),

``ki`` (1/s³) and ``i_clamp`` (rad/s², default Kp·0.05 rad: at most the proportional action of a
0.05 rad error) per joint or for all; the integral restarts with each new goal and on starting.
"""
import numpy as np

from modbot_control.controllers.pid import Pid
from modbot_control.controllers.trajectory import JointTrajectoryController
from modbot_control.errors import ControlError


class ComputedTorqueController(JointTrajectoryController):
    type_name = "modbot_control/ComputedTorqueJointTrajectoryController"
    default_interface = "effort"

    def _init_law(self):
        if self.interface != "effort":
            raise ControlError(f"controller '{self.name}': the computed torque controller commands efforts; "
                               f"/{self.name}/hardware_interface must be effort")
        self.model = self.context.model()
        if self.model.joint_names != self.joints:
            raise ControlError(f"controller '{self.name}': joints must be the model's chain "
                               f"[{', '.join(self.model.joint_names)}] in that order")
        wn, zeta = self._per_joint("omega_n", 20.0), self._per_joint("zeta", 1.0)
        if np.any(wn <= 0) or np.any(zeta <= 0):
            raise ControlError(f"controller '{self.name}': omega_n and zeta must be positive")
        self.kp, self.kd = wn ** 2, 2.0 * zeta * wn                 # eqs. 5.28, 5.29
        ki, i_clamp = self._per_joint("ki", 0.0), self._per_joint("i_clamp", self.kp * 0.05)
        if np.any(ki < 0) or np.any(i_clamp < 0):
            raise ControlError(f"controller '{self.name}': ki and i_clamp must not be negative")
        self.pids = [Pid(0.0, i=ki[k], i_clamp=i_clamp[k], antiwindup=True)      # none without ki:
                     for k in range(len(self.joints))] if np.any(ki > 0) else []   # eq. 5.23 alone
        armature = getattr(self.hw, "armature", {}) or {}
        self.armature = np.array([float(armature.get(j, 0.0)) for j in self.joints])

    def _per_joint(self, key, default):
        """/<name>/<key> per joint: a number, or a {joint: number} dict; else ``default`` (a number
        or a per-joint array)."""
        fallback = np.broadcast_to(np.asarray(default, dtype=float), (len(self.joints),))
        value = self.param(key, None)
        try:
            if isinstance(value, dict):
                return np.array([float(value.get(j, fallback[k])) for k, j in enumerate(self.joints)])
            return fallback.copy() if value is None else np.full(len(self.joints), float(value))
        except (TypeError, ValueError):
            raise ControlError(f"controller '{self.name}': /{self.name}/{key} must be a number or a dict of "
                               f"numbers by joint, not {value!r}") from None

    def command(self, desired, actual, period):
        e, ed = desired.position - actual.position, desired.velocity - actual.velocity
        integral = np.array([pid.compute(e[k], 0.0, period) for k, pid in enumerate(self.pids)]) if self.pids else 0.0
        a = desired.acceleration + self.kp * e + self.kd * ed + integral
        return self.model.rnea(actual.position, actual.velocity, a) + self.armature * a
