"""The controller manager (thesis §5.3, ros_control's ControllerManager), without ROS.

One loop, ``cycle(time, period)``: ``hw.read`` → pending controller switch → ``update`` of every
running controller → ``hw.write``. Loading reads a controller's parameters (the dict under
``/<name>/``, with its ``type``); switching checks names, strictness and resource conflicts and
asks the hardware (``prepare_switch``), then happens between two update cycles. A joint that a
stopping controller releases and no starting controller claims **holds its measured position**,
and every joint holds from the first cycle on: a joint is never left without a command.
"""
import statistics
import threading
import time as _time
from collections import deque
from dataclasses import dataclass, field
from typing import Callable, Dict, List, Optional

from modbot_control.controller import REGISTRY, ControllerContext, controller_class
from modbot_control.errors import ControlError

BEST_EFFORT, STRICT = 1, 2


@dataclass
class Loaded:
    controller: object
    type_name: str
    state: str = "initialized"          # initialized | running | stopped


@dataclass
class _Switch:
    start: List[str]
    stop: List[str]
    start_claims: Dict[str, str]
    stop_claims: Dict[str, str]
    done: threading.Event = field(default_factory=threading.Event)


class LoopStats:
    """Cycle timing over the last ``window`` cycles: period, compute time, overruns."""

    def __init__(self, period, window=2000):
        self.period, self.cycles, self.overruns = period, 0, 0
        self._compute, self._stamps = deque(maxlen=window), deque(maxlen=window)

    def record(self, started, finished):
        self.cycles += 1
        self._compute.append(finished - started)
        self._stamps.append(started)
        if finished - started > self.period:
            self.overruns += 1

    def summary(self):
        c = sorted(self._compute)
        if not c:
            return {"cycles": 0}
        span = self._stamps[-1] - self._stamps[0]
        return {"cycles": self.cycles, "overruns": self.overruns, "period": self.period,
                "achieved_rate": (len(self._stamps) - 1) / span if span > 0 else 0.0,
                "cycle_median": statistics.median(c), "cycle_p99": c[min(len(c) - 1, int(0.99 * len(c)))],
                "cycle_max": c[-1]}


class ControllerManager:
    """Loads, switches and runs controllers on one RobotHW."""

    def __init__(self, hw, params: Callable[[str], Optional[dict]], context=None, period=0.001):
        self.hw, self._params = hw, params
        self.context = context or ControllerContext()
        self.period = period
        self.controllers: Dict[str, Loaded] = {}
        self._lock = threading.RLock()
        self._pending: Optional[_Switch] = None
        self._started = False
        self.stats = LoopStats(period)
        self._last_time = 0.0
        self.log: Callable[[str], None] = lambda message: None

    # the real-time loop
    def cycle(self, time, period):
        t0 = _time.perf_counter()
        self._last_time = time
        self.hw.read(time, period)
        if not self._started:
            self._hold(self.hw.joint_names)
            self._started = True
        self._do_pending_switch(time)
        self._check_faults()
        for loaded in list(self.controllers.values()):
            if loaded.state == "running":
                loaded.controller.update(time, period)
        self.hw.write(time, period)
        self.stats.record(t0, _time.perf_counter())

    def _check_faults(self):
        """Hardware that reports faults (``pop_faults``, the servo bus): log each, and stop every
        controller that commands joints, so that all joints hold (the faulty one is disabled by the
        hardware); they start again only when asked, after ``hw.enable()``."""
        faults = self.hw.pop_faults() if hasattr(self.hw, "pop_faults") else ()
        if not faults:
            return
        for fault in faults:
            self.log(f"hardware fault: {fault}")
        commanding = [n for n, c in self.controllers.items() if c.state == "running" and c.controller.claims]
        if commanding and self._pending is None:
            self.switch([], commanding, strictness=BEST_EFFORT)
            self._do_pending_switch(self._last_time)
            self.log(f"stopped {', '.join(commanding)} after the fault: the joints hold until re-enabled")

    def _hold(self, joints):
        """Hold joints at their measured position (the safest command the hardware offers)."""
        hold = {}
        for name in joints:
            j = self.hw.joints[name]
            interface = next((i for i in ("position", "velocity", "effort") if i in j.interfaces), None)
            hold[name] = interface
            value = j.position if interface == "position" else 0.0
            j.set_command(interface, value)
            if interface != "position":
                self.log(f"joint {name} offers no position interface: holding with zero {interface}")
        if hold:
            self.hw.do_switch(hold, {})

    def _do_pending_switch(self, time):
        with self._lock:
            switch, self._pending = self._pending, None
        if switch is None:
            return
        for name in switch.stop:
            self.controllers[name].controller.stopping(time)
            self.controllers[name].state = "stopped"
        self.hw.do_switch(switch.start_claims, switch.stop_claims)
        released = [j for j in switch.stop_claims if j not in switch.start_claims]
        self._hold(released)
        for name in switch.start:
            self.controllers[name].controller.starting(time)
            self.controllers[name].state = "running"
        switch.done.set()

    # services
    def load(self, name):
        with self._lock:
            if name in self.controllers:
                raise ControlError(f"controller '{name}' is already loaded")
            params = self._params(name)
            if not isinstance(params, dict):
                raise ControlError(f"controller '{name}': no parameters under /{name} (it needs at least 'type')")
            if "type" not in params:
                raise ControlError(f"controller '{name}': /{name}/type is not set")
            cls = controller_class(params["type"])
            controller = cls(name, self.hw, params, self.context)
            for joint, interface in controller.claims.items():
                if interface not in self.hw.interfaces(joint):
                    raise ControlError(f"controller '{name}' wants the {interface} interface of {joint}, "
                                       f"which this hardware does not offer ({', '.join(self.hw.interfaces(joint))})")
            self.controllers[name] = Loaded(controller, params["type"])
            return controller

    def unload(self, name):
        with self._lock:
            if name not in self.controllers:
                raise ControlError(f"controller '{name}' is not loaded")
            if self.controllers[name].state == "running":
                raise ControlError(f"controller '{name}' is running: stop it before unloading")
            del self.controllers[name]

    def switch(self, start, stop, strictness=STRICT, start_asap=False, timeout=0.0, wait=None):
        """Start and stop controllers between two cycles; raises ControlError saying why not.

        ``wait``: a callable(event, timeout) that blocks until the loop did the switch (the ROS
        node's loop thread), or None to leave it pending for the next ``cycle`` call.
        """
        if strictness not in (BEST_EFFORT, STRICT):
            self.log(f"unknown strictness {strictness}: using BEST_EFFORT")
            strictness = BEST_EFFORT
        start, stop = list(start), list(stop)
        both = sorted(set(start) & set(stop))
        if both:
            raise ControlError(f"controller(s) {', '.join(both)} both in the start and the stop list")
        with self._lock:
            if self._pending is not None:
                raise ControlError("another controller switch is in progress")
            start, stop = self._check_names(start, stop, strictness)
            running = {n for n, c in self.controllers.items() if c.state == "running"} - set(stop)
            owners: Dict[str, List[str]] = {}
            for n in sorted(running | set(start)):
                for joint in self.controllers[n].controller.claims:
                    owners.setdefault(joint, []).append(n)
            for joint, names in sorted(owners.items()):
                if len(names) > 1:
                    raise ControlError(f"Resource conflict on [{joint}]. Controllers = [{', '.join(names)}]")
            start_claims = {j: i for n in start for j, i in self.controllers[n].controller.claims.items()}
            stop_claims = {j: i for n in stop for j, i in self.controllers[n].controller.claims.items()}
            reason = self.hw.prepare_switch(start_claims, stop_claims)
            if reason:
                raise ControlError(f"the hardware refused the switch: {reason}")
            switch = _Switch(start, stop, start_claims, stop_claims)
            self._pending = switch
        if wait is not None and not wait(switch.done, timeout if timeout > 0 else None):
            with self._lock:
                if self._pending is switch:
                    self._pending = None
                    raise ControlError(f"the switch did not happen within {timeout} s (is the loop running?)")
        return switch

    def _check_names(self, start, stop, strictness):
        problems, keep_start, keep_stop = [], [], []
        for n in start:
            if n not in self.controllers:
                problems.append(f"cannot start '{n}': not loaded")
            elif self.controllers[n].state == "running":
                problems.append(f"cannot start '{n}': already running")
            else:
                keep_start.append(n)
        for n in stop:
            if n not in self.controllers:
                problems.append(f"cannot stop '{n}': not loaded")
            elif self.controllers[n].state != "running":
                problems.append(f"cannot stop '{n}': not running")
            else:
                keep_stop.append(n)
        if problems and strictness == STRICT:
            raise ControlError("; ".join(problems))
        for p in problems:
            self.log(p + " (BEST_EFFORT: ignored)")
        return keep_start, keep_stop

    def list(self):
        """(name, state, type, {interface: [joints]}) of every loaded controller."""
        out = []
        for name, c in self.controllers.items():
            by_interface: Dict[str, List[str]] = {}
            for joint, interface in c.controller.claims.items():
                by_interface.setdefault(interface, []).append(joint)
            out.append((name, c.state, c.type_name, by_interface))
        return out

    @staticmethod
    def types():
        return sorted(REGISTRY)
