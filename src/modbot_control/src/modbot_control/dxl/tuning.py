"""Step-response tuning of one servo's inner loop (thesis §7.1.6, Figs. 7.10-7.15, Table 7.2).

For each set of gains the servo is brought to rest, given a step (velocity mode: a goal velocity
of ``amplitude`` rad/s; position mode: ``amplitude`` rad from where it stands), and its response
is sampled over the bus; `step_metrics` gives rise time, overshoot, settling time and
steady-state error — the quantities of Table 7.2 — so gains can be compared as the thesis did
(P until overshoot appears, then I to remove the steady-state error).

>>> m = step_metrics([0.0, 0.1, 0.2, 0.3, 0.4], [0.0, 0.5, 1.1, 1.0, 1.0], 0.0, 1.0)
>>> round(m["overshoot"], 3), m["steady_state_error"]
(0.1, 0.0)
"""
import math
import time as _time

from modbot_control.dxl import units as u
from modbot_control.dxl.control_table import TABLES, EXPECTED_MODEL, OPERATING_MODES
from modbot_control.errors import ControlError

SETTLE = 0.02          # settling band, fraction of the step
REST = 0.3             # s at rest before each step
MAX_REST = 3.0         # s, longest wait for the servo to come to rest
ATTEMPTS = 3           # tries of each register write


def step_metrics(t, y, y0, target):
    """Rise time (10 → 90 %, s), overshoot (fraction of the step), settling time (2 % band, s,
    inf if never) and steady-state error (target − mean of the last 10 % of samples)."""
    if len(t) != len(y) or len(t) < 2:
        raise ValueError("a step response needs at least two samples of time and value")
    step = target - y0
    if step == 0:
        raise ValueError("the step has zero amplitude")
    progress = [(v - y0) / step for v in y]
    t10 = next((ti for ti, p in zip(t, progress) if p >= 0.1), math.inf)
    t90 = next((ti for ti, p in zip(t, progress) if p >= 0.9), math.inf)
    outside = [i for i, p in enumerate(progress) if abs(p - 1.0) > SETTLE]
    if not outside:
        settling = 0.0
    elif outside[-1] == len(t) - 1:
        settling = math.inf                           # still outside the band at the end
    else:
        settling = t[outside[-1] + 1] - t[0]
    tail = y[-max(1, len(y) // 10):]
    return {"rise_time": t90 - t10 if math.isfinite(t90) else math.inf,
            "overshoot": max(0.0, max(progress) - 1.0), "settling_time": settling,
            "steady_state_error": target - sum(tail) / len(tail)}


def parse_gain_sets(text, mode):
    """Gain sets from 'P,I[,D] P,I[,D] …' (register values) for the servo's ``mode`` loop."""
    names = ("velocity_p", "velocity_i") if mode == "velocity" else ("position_p", "position_i", "position_d")
    sets = []
    for group in str(text).split():
        try:
            values = [int(v) for v in group.split(",")]
        except ValueError:
            raise ValueError(f"gains must be integers like 20,3 (P,I), got {group!r}") from None
        if not 1 <= len(values) <= len(names) or min(values) < 0:
            raise ValueError(f"{mode} gains take up to {len(names)} values ({', '.join(names)}), got {group!r}")
        sets.append(dict(zip(names, values)))
    if not sets:
        raise ValueError("give at least one gain set")
    return sets


class StepTest:
    """Step tests of servo ``dxl_id`` on an open `Bus` (Protocol 2.0 velocity/position modes,
    1.0 position mode with its P/I/D Gain registers)."""

    GAIN_REGISTERS = {2.0: {"velocity_p": "velocity_p_gain", "velocity_i": "velocity_i_gain",
                            "position_p": "position_p_gain", "position_i": "position_i_gain",
                            "position_d": "position_d_gain"},
                      1.0: {"position_p": "p_gain", "position_i": "i_gain", "position_d": "d_gain"}}

    def __init__(self, bus, dxl_id, mode, clock=_time.monotonic, sleep=_time.sleep):
        if mode not in ("velocity", "position"):
            raise ValueError(f"mode must be velocity or position, got {mode!r}")
        if bus.protocol == 1.0 and mode == "velocity":
            raise ValueError("Protocol 1.0 has no velocity loop gains (wheel mode); use --mode position")
        self.bus, self.id, self.mode = bus, dxl_id, mode
        self.table = TABLES[EXPECTED_MODEL[bus.protocol]]
        self.clock, self.sleep = clock, sleep
        ident = bus.identify(dxl_id)
        if ident is None:
            raise ControlError(f"no answer from ID {dxl_id} on {bus.port_name} at {bus.baud} bps, "
                               f"Protocol {bus.protocol:.1f}")
        if ident[0] != self.table.model:
            raise ControlError(f"ID {dxl_id} is model {ident[0]}, not the {self.table.name} ({self.table.model})")

    def _write(self, name, value):
        item = self.table[name]
        for _ in range(ATTEMPTS):
            reply = self.bus.write(self.id, item.address, item.encode(value))
            if reply.ok:
                break
        if not reply.ok or reply.error & 0x7F:
            raise ControlError(f"ID {self.id}: writing {name} = {value} failed "
                               f"(result {reply.result}, error 0x{reply.error:02X})")

    def _value(self):
        """The measured quantity: velocity (rad/s) or position (rad)."""
        name = "present_velocity" if self.mode == "velocity" else "present_position"
        if self.bus.protocol == 1.0:
            name = "present_position"
        item = self.table[name]
        reply = self.bus.read(self.id, item.address, item.size)
        if not reply.ok:
            return None
        raw = item.decode(reply.data)
        return u.p2_velocity_to_rad_s(raw) if self.mode == "velocity" else u.ticks_to_rad(raw)

    def _goal(self, value):
        if self.mode == "velocity":
            self._write("goal_velocity", u.rad_s_to_p2_velocity(value))
        else:
            self._write("goal_position", u.rad_to_ticks(value))

    def setup(self):
        """Torque off → the loop's mode → torque on, holding still."""
        self._write("torque_enable", 0)
        if self.bus.protocol == 2.0:
            mode = "velocity" if self.mode == "velocity" else "extended_position"   # any step fits
            self._write("operating_mode", OPERATING_MODES[mode])
        else:
            self._write("cw_angle_limit", 4095)
            self._write("ccw_angle_limit", 4095)          # multi-turn joint mode: any step fits
        start = self._value()
        if start is None:
            raise ControlError(f"ID {self.id} does not answer reads")
        self._goal(0.0 if self.mode == "velocity" else start)
        self._write("torque_enable", 1)

    def run(self, gains, amplitude, duration, rate):
        """One step with ``gains`` from rest: returns (times s, values, start value, target)."""
        for name, value in gains.items():
            self._write(self.GAIN_REGISTERS[self.bus.protocol][name], value)
        y0 = self._rest(abs(amplitude), rate)
        target = y0 + amplitude
        self._goal(target)
        t, y = self._record(duration, rate)
        self._goal(0.0 if self.mode == "velocity" else y0)
        return t, y, y0, target

    def _rest(self, amplitude, rate):
        """Wait (at most MAX_REST s) until the value keeps within 1 % of ``amplitude`` for REST s;
        returns it."""
        start = self.clock()
        while True:
            _, y = self._record(REST, rate)
            if y and (max(y) - min(y) <= 0.01 * amplitude or self.clock() - start > MAX_REST):
                return y[-1]

    def _record(self, duration, rate):
        t0, times, values = self.clock(), [], []
        while True:
            now = self.clock() - t0
            if now > duration:
                return times, values
            value = self._value()
            if value is not None:
                times.append(now)
                values.append(value)
            self.sleep(max(0.0, (len(times) / rate) - (self.clock() - t0)))
