"""The PID compensator of the effort controllers (thesis §5.2.3, Fig. 5.5; §5.3.2), after
control_toolbox::Pid (ROS Noetic):

    u = p·e + i_term + d·ė,    i_term ≈ i·∫e dt,    i_clamp_min ≤ i_term ≤ i_clamp_max

``e`` is the error (set point − measurement) and ``ė`` its rate, which the caller supplies: the
effort controllers pass the velocity error, so the D term acts on the measured motion and a step of
the set point gives no derivative kick. The integral is the forward-Euler sum of ``e·dt``. The
clamp has control_toolbox's two modes:

- ``antiwindup: false``: the error integral ∫e dt accumulates without bound and only the
  term i·∫e dt is clamped at the output. After a long saturation the integral has wound up and
  must be unwound by an equally long error of the other sign before i_term leaves the clamp.
- ``antiwindup: true``: the error integral itself is clamped to [i_clamp_min/i, i_clamp_max/i],
  so it stops accumulating at the clamp and i_term leaves it as soon as the error changes sign.

Gains are ``p`` (required), ``i``, ``d`` (default 0), and ``i_clamp`` (symmetric bound) or
``i_clamp_min``/``i_clamp_max``. Unlike control_toolbox, an omitted clamp means *unbounded*
(control_toolbox defaults it to 0, which silently cancels the integral action).
"""
import math
from numbers import Real

from modbot_control.errors import ControlError


def _number(params, key, where, default):
    value = params.get(key, default)
    if value is None:
        raise ControlError(f"parameter '{where}/{key}' is required")
    if isinstance(value, bool) or not isinstance(value, Real) or math.isnan(value):
        raise ControlError(f"parameter '{where}/{key}' must be a number, not {value!r}")
    return float(value)


class Pid:
    """A PID with integral clamp; ``compute(error, error_dot, dt)`` returns the command.

    >>> pid = Pid(p=2.0, i=1.0, i_clamp=0.5, antiwindup=True)
    >>> pid.compute(1.0, 0.0, 0.1), pid.i_term
    (2.1, 0.1)
    """

    def __init__(self, p, i=0.0, d=0.0, i_clamp=math.inf, i_clamp_min=None, i_clamp_max=None,
                 antiwindup=False):
        self.p, self.i, self.d = float(p), float(i), float(d)
        self.i_clamp_max = float(i_clamp if i_clamp_max is None else i_clamp_max)
        self.i_clamp_min = float(-i_clamp if i_clamp_min is None else i_clamp_min)
        self.antiwindup = bool(antiwindup)
        self.reset()

    @classmethod
    def from_params(cls, params, where):
        """From a ros_control ``pid`` dict; ``where`` (e.g. ``/joint1_controller/pid``) names the
        parameters in errors."""
        if not isinstance(params, dict):
            raise ControlError(f"parameter '{where}' must be a dict with p, i, d, i_clamp, antiwindup")
        values = {key: _number(params, key, where, None if key == "p" else 0.0) for key in ("p", "i", "d")}
        values.update({key: _number(params, key, where, None)
                       for key in ("i_clamp", "i_clamp_min", "i_clamp_max") if key in params})
        for key in ("p", "i", "d", "i_clamp"):
            if values.get(key, 0.0) < 0.0:
                raise ControlError(f"parameter '{where}/{key}' must not be negative (got {values[key]})")
        if "i_clamp" in values and ("i_clamp_min" in values or "i_clamp_max" in values):
            raise ControlError(f"give either '{where}/i_clamp' or '{where}/i_clamp_min'/'_max', not both")
        if values.get("i_clamp_min", -math.inf) > values.get("i_clamp_max", math.inf):
            raise ControlError(f"parameter '{where}/i_clamp_min' exceeds '{where}/i_clamp_max'")
        antiwindup = params.get("antiwindup", False)
        if not isinstance(antiwindup, bool):
            raise ControlError(f"parameter '{where}/antiwindup' must be true or false, not {antiwindup!r}")
        values.setdefault("i_clamp", math.inf)
        return cls(**values, antiwindup=antiwindup)

    def reset(self):
        """Forget the integral and the last terms (called when a controller starts)."""
        self.i_error = 0.0                      # ∫e dt
        self.error = self.error_dot = 0.0
        self.p_term = self.i_term = self.d_term = self.command = 0.0

    def compute(self, error, error_dot, dt):
        """The command for this cycle; integrates ``error`` over ``dt`` s (no integration if dt ≤ 0)."""
        if not (math.isfinite(error) and math.isfinite(error_dot)):
            raise ControlError(f"PID input is not finite (error {error}, error rate {error_dot})")
        self.error, self.error_dot = error, error_dot
        if dt > 0.0:
            self.i_error += error * dt
        if self.antiwindup and self.i > 0.0:
            self.i_error = min(max(self.i_error, self.i_clamp_min / self.i), self.i_clamp_max / self.i)
        self.p_term = self.p * error
        self.i_term = min(max(self.i * self.i_error, self.i_clamp_min), self.i_clamp_max)
        self.d_term = self.d * error_dot
        self.command = self.p_term + self.i_term + self.d_term
        return self.command
