"""The simulated gripper behind `GripperHardware`: SimHW's ``gripper_servo`` through the controller manager.

    rosrun modbot_control controller_manager _hardware:=sim _controllers:=.../thesis_3dof_controllers.yaml
    rosrun modbot_control spawner joint_state_controller arm_controller gripper_controller
    rosrun modbot_gripper gripper_server _driver:=sim

The second driver of the gripper server (issue 6, "In simulation"). The Arduino firmware's part,
its rules 2-4 (the set-point ramp, the load stop, the hold), runs in the control loop on simulated
time: ``gripper_controller`` is a ``modbot_control/GripperServoController`` (see
`modbot_control.controllers.gripper_servo`, whose parameters set the slew rate, the stall
samples and the settle angle), so a grasp is the same whatever the wall clock does (issue 18).
This driver is its serial link:

- a WRITE is a ``modbot_msgs/GripperServoCommand`` on ``/gripper_controller/command`` (the angle in
  rad, 0 open - π closed, and the load threshold in N·m); its acknowledgement is the first
  ``/gripper_controller/state`` that carries its sequence number, i.e. the state of the loop
  cycle that took it;
- a READ is the latest ``/gripper_controller/state`` (one per 20 ms of simulated time). The load is
  the joint's ``|effort|``, the servo torque (N·m) that SimHW reports (`modbot_control.sim_hw`), so
  the server's load model is `TorqueLoad` and every threshold is in N·m.

A state's ``angle_deg`` is the simulated joint's measured angle (the real servo gives none, and
the firmware reports its set-point), ``current_a`` the load in N·m and ``uptime_s`` the simulated
time of the sample.

The link fails when no state comes for ``timeout`` s (wall clock): the driver closes itself, and
the server reconnects when the simulation is back.

Parameters of the gripper server with ``_driver:=sim`` (defaults): ``controller``
(gripper_controller), ``reply_timeout`` (1 s without a state), ``boot_timeout`` (5 s for the
controller to appear), and the load thresholds in N·m, under the serial driver's names:
``current_threshold`` (0.25), ``min_current_threshold`` (0.1) and ``max_current_threshold`` (0.35).
The free fingers need at most 0.02 N·m, with a single spike near 0.17 N·m when they start
from rest, which the controller's two samples in a row filter. Blocked fingers load the servo
with about a third of its stall torque, 0.43 N·m, or more (only the blocked finger joints'
motors saturate), so a threshold above 0.35 N·m might never be reached.
"""
import math
import threading
import time
from dataclasses import dataclass

import rospy

from modbot_gripper.errors import GripperError
from modbot_msgs.msg import GripperServoCommand, GripperServoState

CONTROLLER = "gripper_controller"
DEFAULT_THRESHOLD_NM = GripperServoCommand.DEFAULT_THRESHOLD     # the controller's too
MIN_THRESHOLD_NM = 0.10            # above free motion (0.02 N·m; its 0.17 N·m start-up spike lasts one sample)
MAX_THRESHOLD_NM = 0.35            # blocked fingers reach about 0.43 N·m
RANGE_DEG = (GripperServoCommand.MIN_ANGLE_DEG, GripperServoCommand.MAX_ANGLE_DEG)    # the servo's


@dataclass(frozen=True)
class SimGripperState:
    """A `GripperState` of the simulated gripper (the fields of `modbot_gripper.server.GripperState`)."""

    commanded_deg: float
    angle_deg: float
    current_a: float                # the load, N·m (`TorqueLoad`)
    threshold_a: float              # N·m
    moving: bool
    stalled: bool
    at_target: bool
    uptime_s: float                 # simulated time of the sample
    stamp: float                    # time.monotonic() at reception


class SimGripperDriver:
    """`GripperHardware` on the simulated ``gripper_servo`` (needs an initialised rospy node).

    ``timeout`` (s, wall clock): the longest wait for a state before the link counts as failed.
    ``boot_timeout`` (s): how long `open` waits for the controller's state and command subscriber.
    """

    def __init__(self, controller=CONTROLLER, timeout=1.0, boot_timeout=5.0):
        self.controller = controller.strip("/")
        self.topic = f"/{self.controller}/command"
        self.port = f"{self.controller} (simulation, {self.topic})"
        self.timeout, self.boot_timeout = timeout, boot_timeout
        self.info = None
        self._state = None              # the latest SimGripperState
        self._seq = 0                   # of the last WRITE sent
        self._seen = 0                  # command_seq of the latest state
        self._cv = threading.Condition()
        self._sub = self._pub = None

    # --- connection -------------------------------------------------------------------------
    def open(self):
        """Subscribe to the controller's state and publish its commands; raises `GripperError`."""
        self.close()
        self._sub = rospy.Subscriber(f"/{self.controller}/state", GripperServoState, self._on_state, queue_size=10)
        self._pub = rospy.Publisher(self.topic, GripperServoCommand, queue_size=10)
        deadline = time.monotonic() + self.boot_timeout
        with self._cv:
            while self._state is None or self._pub.get_num_connections() == 0:
                if time.monotonic() >= deadline or rospy.is_shutdown():
                    break
                self._cv.wait(0.02)
            ready = self._state is not None and self._pub.get_num_connections() > 0
        if not ready:
            self.close()
            raise GripperError(f"cannot open the simulated gripper: no /{self.controller}/state within "
                               f"{self.boot_timeout:g} s: is the controller manager running with _hardware:=sim, "
                               f"and {self.controller} started (rosrun modbot_control spawner {self.controller})?")
        self._seq = self._seen          # a restarted driver goes on from the controller's count

    def close(self):
        """Stop publishing and unsubscribe (a no-op when closed)."""
        with self._cv:
            for handle in (self._sub, self._pub):
                if handle is not None:
                    handle.unregister()
            self._sub = self._pub = None
            self._state = None

    @property
    def is_open(self):
        return self._pub is not None

    def describe(self):
        return (f"simulated servo through {self.controller}, the firmware's rules in the control loop, "
                f"load = |effort|")

    # --- requests -----------------------------------------------------------------------------
    def command(self, angle_deg, current_threshold_a=None):
        """Start a motion to ``angle_deg`` (0 open - 180 closed); stop when the load passes the threshold
        (N·m). Returns the state of the loop cycle that took the command."""
        lo, hi = RANGE_DEG
        if not (isinstance(angle_deg, (int, float)) and math.isfinite(angle_deg) and lo <= angle_deg <= hi):
            raise GripperError(f"servo angle {angle_deg!r} deg outside [{lo:g}, {hi:g}] deg")
        if current_threshold_a is not None and not (math.isfinite(current_threshold_a) and current_threshold_a > 0):
            raise GripperError(f"load threshold {current_threshold_a!r} N m must be positive")
        with self._cv:
            self._check_open()
            self._seq += 1
            seq = self._seq
            self._pub.publish(GripperServoCommand(seq=seq, position=math.radians(angle_deg),
                                                  threshold=current_threshold_a or 0.0))
            if not self._cv.wait_for(lambda: self._seen >= seq or self._pub is None, self.timeout):
                self._failed(f"no state acknowledged the command within {self.timeout:g} s")
            self._check_open()
            return self._state

    def read_state(self):
        with self._cv:
            self._check_open()
            age = time.monotonic() - self._state.stamp
            if age > self.timeout:
                self._failed(f"no /{self.controller}/state for {age:.2f} s (more than {self.timeout:g} s)")
            return self._state

    def _check_open(self):
        if self._pub is None:
            raise GripperError(f"the simulated gripper driver for {self.controller} is not open")

    def _failed(self, why):
        self.close()
        raise GripperError(f"the simulated gripper {self.controller} failed: {why}; did the simulation stop?")

    def _on_state(self, msg):
        state = SimGripperState(math.degrees(msg.target), math.degrees(msg.position), msg.load, msg.threshold,
                                not (msg.stalled or msg.at_target), msg.stalled, msg.at_target,
                                msg.header.stamp.to_sec(), time.monotonic())
        with self._cv:
            if self._sub is None:
                return
            self._state, self._seen = state, msg.command_seq
            self._cv.notify_all()


def from_params(param, stall_torque):
    """(load model, (default, min, max) thresholds in N·m, driver) from the server's parameters.

    ``param(name, default, kind=float)`` reads one private parameter (``server_ros._param``).
    """
    from modbot_gripper.server import TorqueLoad
    driver = SimGripperDriver(controller=param("controller", CONTROLLER, str), timeout=param("reply_timeout", 1.0),
                              boot_timeout=param("boot_timeout", 5.0))
    if not driver.timeout > 0:
        raise GripperError("parameter ~reply_timeout must be positive")
    return TorqueLoad(stall_torque), (DEFAULT_THRESHOLD_NM, MIN_THRESHOLD_NM, MAX_THRESHOLD_NM), driver
