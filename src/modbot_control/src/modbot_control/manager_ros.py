"""ROS side of the controller manager: services, /clock in simulation, statistics, the loop.

Services under ``/controller_manager/`` with the controller_manager_msgs interfaces:
list_controllers, list_controller_types, load_controller, unload_controller,
switch_controller, reload_controller_libraries (refused while controllers are loaded, as upstream;
``force_kill`` stops and unloads them all first). Each loaded controller gets its ROS adapter (topics, actions) from its
``ros_adapter`` attribute. With a simulated hardware (one that has ``advance`` and ``sim_time``)
the loop advances physics by exactly one period per cycle and publishes /clock every
``clock_every`` cycles of simulated time (at its multiples, the time at the start of the cycle; a
publish costs a write per subscriber, and every node with /use_sim_time is one: the loop writes
/clock to their sockets itself, with no queue thread per subscriber); the pace against wall time is
``real_time_factor`` (0 = as fast as possible), kept at each /clock: the loop sleeps only before a
cycle that publishes it (no other node sees the simulated time in between; a sleep and its
wake-up cost about 25 µs of CPU at load 20). This node's own ROS time is set by the loop as it
publishes (it does not subscribe to its own /clock). On real hardware it runs at the rate on wall time. Loop statistics go to ``/controller_manager/statistics`` (diagnostic_msgs) once a
second. With hardware that reports faults, ``/controller_manager/enable`` (std_srvs/Trigger) re-enables it
after a fault: the loop does it between two cycles (`ControllerManager.enable`), and says how it went.
"""
import importlib
import time as _time
import warnings

import rospy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger, TriggerResponse

from modbot_control.errors import ControlError
from controller_manager_msgs.msg import ControllerState, HardwareInterfaceResources
from controller_manager_msgs.srv import (ListControllers, ListControllersResponse, ListControllerTypes,
                                         ListControllerTypesResponse, LoadController, LoadControllerResponse,
                                         ReloadControllerLibraries, ReloadControllerLibrariesResponse,
                                         SwitchController, SwitchControllerResponse, UnloadController,
                                         UnloadControllerResponse)

INTERFACE_TYPES = {"position": "hardware_interface::PositionJointInterface",
                   "velocity": "hardware_interface::VelocityJointInterface",
                   "effort": "hardware_interface::EffortJointInterface"}


def ros_params(name):
    """A controller's parameters: the dict under /<name>/ on the parameter server."""
    key = f"/{name}"
    return rospy.get_param(key) if rospy.has_param(key) else None


def _synchronous_publisher(topic, data_class):
    """A publisher whose ``publish`` writes to every subscriber's socket in the caller's thread
    (rospy's ``queue_size=None``): no queue and no thread per subscriber to wake, and to hand the
    GIL to, for each message (rospy's queued publish also yields with ``time.sleep(0)``). For small
    messages only: a subscriber that stops reading blocks the caller once its socket buffer is full
    (for /clock's 12-byte messages at 100 Hz, after tens of minutes)."""
    with warnings.catch_warnings():         # rospy warns of queue_size=None (it wants it explicit)
        warnings.simplefilter("ignore", SyntaxWarning)
        return rospy.Publisher(topic, data_class, queue_size=None)


def _unsubscribe_own_clock():
    """Stop this node's subscription to /clock, which rospy makes for every node on /use_sim_time
    (a socket write per message and a reader thread to wake), when this node is the clock: the
    loop then sets the node's ROS time itself as it publishes. False if the node is not on
    simulated time (no such subscription)."""
    from rospy.impl import simtime
    subscriber = getattr(simtime, "_clock_sub", None)
    if subscriber is None:
        return False
    subscriber.unregister()
    return True


class ControllerManagerRos:
    def __init__(self, manager, ns="/controller_manager", real_time_factor=1.0, clock_every=1):
        self.m, self.ns = manager, ns
        self.real_time_factor = real_time_factor
        self.clock_every = clock_every
        self.simulated = hasattr(manager.hw, "advance") and hasattr(manager.hw, "sim_time")
        self.adapters = {}
        manager.log = rospy.logerr
        self.clock_pub = _synchronous_publisher("/clock", Clock) if self.simulated else None
        self.own_clock = self.simulated and _unsubscribe_own_clock()
        self.stats_pub = rospy.Publisher(f"{ns}/statistics", DiagnosticArray, queue_size=1)
        self.faulty = hasattr(manager.hw, "pop_faults")       # hardware that reports faults (the servo bus)
        if self.faulty:
            self.diag_pub = rospy.Publisher("/diagnostics", DiagnosticArray, queue_size=1)
            self.enable_srv = rospy.Service(f"{ns}/enable", Trigger, self._enable)
        self.services = [
            rospy.Service(f"{ns}/list_controllers", ListControllers, self._list),
            rospy.Service(f"{ns}/list_controller_types", ListControllerTypes, self._types),
            rospy.Service(f"{ns}/load_controller", LoadController, self._load),
            rospy.Service(f"{ns}/unload_controller", UnloadController, self._unload),
            rospy.Service(f"{ns}/switch_controller", SwitchController, self._switch),
            rospy.Service(f"{ns}/reload_controller_libraries", ReloadControllerLibraries, self._reload),
        ]

    # services
    def _list(self, _):
        out = []
        for name, state, type_name, claims in self.m.list():
            out.append(ControllerState(name=name, state=state, type=type_name, claimed_resources=[
                HardwareInterfaceResources(hardware_interface=INTERFACE_TYPES[i], resources=sorted(j))
                for i, j in sorted(claims.items())]))
        return ListControllersResponse(controller=out)

    def _types(self, _):
        types = self.m.types()
        return ListControllerTypesResponse(types=types, base_classes=["controller_interface::ControllerBase"] * len(types))

    def _load(self, req):
        try:
            controller = self.m.load(req.name)
        except ControlError as e:
            rospy.logerr(f"load_controller: {e}")
            return LoadControllerResponse(ok=False)
        path = getattr(controller, "ros_adapter", None)
        if path:
            module, _, cls = path.partition(":")
            try:
                self.adapters[req.name] = getattr(importlib.import_module(module), cls)(controller, f"/{req.name}")
            except Exception as e:      # a broken adapter must not leave a half-loaded controller
                self.m.unload(req.name)
                rospy.logerr(f"load_controller: '{req.name}': its ROS interface failed: {e}")
                return LoadControllerResponse(ok=False)
        rospy.loginfo(f"loaded controller '{req.name}' ({self.m.controllers[req.name].type_name})")
        return LoadControllerResponse(ok=True)

    def _unload(self, req):
        try:
            self._unload_one(req.name)
        except ControlError as e:
            rospy.logerr(f"unload_controller: {e}")
            return UnloadControllerResponse(ok=False)
        return UnloadControllerResponse(ok=True)

    def _unload_one(self, name):
        self.m.unload(name)
        adapter = self.adapters.pop(name, None)
        if adapter is not None:
            adapter.shutdown()

    def _reload(self, req):
        try:
            if req.force_kill and self.m.controllers:
                rospy.loginfo("reload_controller_libraries: force_kill: stopping and unloading every controller")
                running = [n for n, c in self.m.controllers.items() if c.state == "running"]
                self.m.switch([], running, wait=lambda event, timeout: event.wait(30.0))
                for name in list(self.m.controllers):
                    self._unload_one(name)
            modules = self.m.reload_libraries()
        except (ControlError, ImportError, SyntaxError) as e:
            rospy.logerr(f"reload_controller_libraries: {e}")
            return ReloadControllerLibrariesResponse(ok=False)
        rospy.loginfo(f"reload_controller_libraries: reloaded {', '.join(modules)}")
        return ReloadControllerLibrariesResponse(ok=True)

    def _switch(self, req):
        try:
            self.m.switch(req.start_controllers, req.stop_controllers, req.strictness, req.start_asap,
                          req.timeout, wait=lambda event, timeout: event.wait(timeout if timeout else 30.0))
        except ControlError as e:
            rospy.logerr(f"switch_controller: {e}")
            return SwitchControllerResponse(ok=False)
        return SwitchControllerResponse(ok=True)

    # the loop
    def spin(self, rate):
        period = 1.0 / rate
        self.m.period = self.m.stats.period = period
        wall_start, next_stats = _time.monotonic(), _time.monotonic() + 1.0
        ticks = 0
        while not rospy.is_shutdown():
            t = self.m.hw.sim_time if self.simulated else rospy.get_time()
            if self.simulated and round(t / period) % self.clock_every == 0:
                stamp = rospy.Time.from_sec(t)
                self.clock_pub.publish(Clock(clock=stamp))
                if self.own_clock:
                    rospy.rostime._set_rostime(stamp)       # what rospy's /clock callback does
            started = _time.perf_counter()
            called = self.m.cycle(t, period)
            if self.simulated:
                self.m.hw.advance(period)
            elif not called and _time.perf_counter() - started > period:
                rospy.logwarn_throttle(5.0, f"controller_manager: a cycle took "
                                            f"{(_time.perf_counter() - started) * 1e3:.2f} ms, longer than the "
                                            f"{period * 1e3:.2f} ms period (see {self.ns}/statistics)")
            ticks += 1
            now = _time.monotonic()
            if now >= next_stats:
                self._publish_stats()
                if self.faulty:
                    self._publish_diagnostics()
                next_stats = now + 1.0
            if called:                          # enable & co. took their time: no catching up
                wall_start, ticks = _time.monotonic(), 0
                continue
            if self.simulated and (self.real_time_factor <= 0 or round(self.m.hw.sim_time / period) % self.clock_every):
                continue                        # paced only before a /clock cycle: no node sees the time between
            target = wall_start + ticks * period / (self.real_time_factor if self.simulated else 1.0)
            delay = target - _time.monotonic()
            if delay > 0:
                _time.sleep(delay)
            elif delay < -0.5:                  # far behind (e.g. a stall): do not try to catch up
                wall_start, ticks = _time.monotonic(), 0

    def _enable(self, _):
        try:
            self.m.enable()
        except ControlError as e:
            return TriggerResponse(success=False, message=str(e))
        return TriggerResponse(success=True, message="hardware enabled; start the controllers again")

    def _publish_diagnostics(self):
        d = self.m.hw.diagnostics()
        bus = DiagnosticStatus(name="dynamixel bus", hardware_id=str(d.get("port")),
                               level=DiagnosticStatus.OK if d.get("state") == "running" else DiagnosticStatus.ERROR,
                               message=str(d.get("state")),
                               values=[KeyValue(key=k, value=str(v)) for k, v in sorted(d.items()) if k != "servos"])
        servos = [DiagnosticStatus(name=f"dynamixel {name}", hardware_id=f"id {s['id']}",
                                   level=DiagnosticStatus.ERROR if s.get("fault") else DiagnosticStatus.OK,
                                   message=s.get("fault") or "ok",
                                   values=[KeyValue(key=k, value=str(v)) for k, v in sorted(s.items())])
                  for name, s in sorted(d.get("servos", {}).items())]
        msg = DiagnosticArray(status=[bus] + servos)
        msg.header.stamp = rospy.Time.now()
        self.diag_pub.publish(msg)

    def _publish_stats(self):
        s = self.m.stats.summary()
        level = DiagnosticStatus.WARN if s.get("overruns", 0) and s.get("cycle_p99", 0) > self.m.period \
            else DiagnosticStatus.OK
        status = DiagnosticStatus(level=level, name="controller_manager loop", hardware_id=type(self.m.hw).__name__,
                                  message=f"{s.get('achieved_rate', 0):.1f} Hz",
                                  values=[KeyValue(key=k, value=f"{v:.6g}" if isinstance(v, float) else str(v))
                                          for k, v in sorted(s.items())])
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = rospy.Time.from_sec(self.m.hw.sim_time) if self.simulated else rospy.Time.now()
        self.stats_pub.publish(msg)

    def shutdown(self):
        for adapter in self.adapters.values():
            adapter.shutdown()
