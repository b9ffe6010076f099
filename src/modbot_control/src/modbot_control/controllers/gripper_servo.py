"""The simulated gripper servo's firmware in the control loop: firmware 1.1's rules on simulated time.

The controller (``modbot_control/GripperServoController``) plays the Arduino firmware's part for
SimHW's ``gripper_servo`` (thesis §5.3.6; ``modbot_gripper/firmware.py`` is the real firmware,
tick for tick). It runs in the controller manager's loop, so a WRITE taken at simulated time t
gives the same closing, stop and hold whatever the wall clock does (issue 18):

- a command (`command`, from the gripper server's sim driver) sets the target and the load
  threshold (N·m); the loop takes it at the start of the next servo frame (every
  ``1 / sample_rate`` s, 20 ms, at the multiples of it of the loop's time, as the firmware reads a
  request in its tick), so a motion starts on that grid whenever its WRITE arrived;
- every cycle the set-point moves toward the target at the slew rate (300 deg/s, the firmware's)
  and is written to the joint's position interface;
- at each frame the firmware samples the load
  ``|effort|`` and the measured angle (`SimServo.sample`): a load above the threshold on
  ``stall_samples`` samples in a row while moving stops the motion there. The set-point is then
  past the contact, so the fingers push on, and the hold of firmware 1.1 (rule 4) regulates the
  load to the threshold, one decision per sample: above the threshold it backs the set-point off
  by ``0.1° + excess / 0.43 N·m per °`` (at most 1°, and at most 15° from the stop angle), below
  ``threshold − 0.065 N·m`` it steps back in by 0.1° (never past the stop angle); STALLED is set
  at the first sample at or below the threshold. So the held grip force follows ``max_effort``
  as on the firmware (the gains are the firmware's 50 mA per 0.1° and 75 mA band, in N·m with
  the server's current model). A move away from the obstacle of the last stop is exempt while
  the obstacle still loads the servo, or a holding gripper could never open. Unlike the
  firmware, only a load below the threshold *during a motion* ends that exemption: the load of
  a held box dips below it now and then while the arm swings it about;
- after each sample, the state (`ServoState`) goes to ``publisher``
  (``<name>/state`` through the ROS adapter), stamped with the loop's time.

Parameters (under ``/<name>/``): ``joints`` (one joint with a position interface), ``slew_rate``
(300 deg/s), ``stall_samples`` (2), ``settle_angle`` (1 deg: ``at_target`` needs the fingers
within it), ``sample_rate`` (50 Hz), ``current_threshold`` (0.25 N·m until a command sets one).
The free fingers need at most 0.02 N·m, with a single spike near 0.17 N·m when they start from
rest; two samples in a row filter that spike. Blocked fingers load the servo with about a third
of its stall torque, 0.43 N·m, or more.
"""
import collections
import math
from dataclasses import dataclass
from numbers import Real

from modbot_control.controller import Controller
from modbot_control.errors import ControlError
from modbot_msgs.msg import GripperServoCommand

SLEW_DEG_S = 300.0                 # the firmware's set-point rate (modbot_gripper.firmware.SLEW_DEG_S)
STALL_SAMPLES = 2
SETTLE_DEG = 1.0
SAMPLE_RATE = 50.0                 # Hz of simulated time: one decision per 20 ms servo frame
DEFAULT_THRESHOLD_NM = GripperServoCommand.DEFAULT_THRESHOLD     # N·m, the sim driver's default too
RANGE_DEG = (GripperServoCommand.MIN_ANGLE_DEG, GripperServoCommand.MAX_ANGLE_DEG)    # the servo's
# the hold (firmware.py rule 4) in N·m: 1 A of the 1201MG is 0.868 N·m (modbot_gripper.server.ServoCurrentModel)
HOLD_NM_PER_DEG = 0.43             # back-off gain: the firmware's 0.1 deg per 50 mA of excess
HOLD_BAND_NM = 0.065               # the firmware's 75 mA hysteresis
HOLD_STEP_MAX_DEG = 1.0
HOLD_STEP_IN_DEG = 0.1
HOLD_BACKOFF_MAX_DEG = 15.0


class SimServo:
    """The firmware's motion rules (``firmware.py`` rules 2 to 4) on a measured angle and load.

    Pure: times are seconds on any clock (the controller uses the loop's simulated one), angles degrees.

    >>> s = SimServo(angle_deg=0.0, threshold=0.25, now=0.0)
    >>> s.command(90.0, None, now=0.0); s.advance(0.1)            # 300 deg/s
    30.0
    >>> s.sample(0.3, 30.0, 0.1), s.sample(0.3, 30.0, 0.12)     # two loaded samples: stop
    (False, True)
    >>> s.setpoint, s.stalled                                 # the set-point ran on to 36 deg; the hold
    (36.0, False)
    >>> s.sample(0.45, 30.0, 0.14), round(s.setpoint, 3)      # backs it off by 0.1 + 0.2 / 0.43 deg
    (True, 35.435)
    >>> s.sample(0.24, 30.0, 0.16), s.stalled, s.target == s.setpoint  # at the threshold: STALLED
    (False, True, True)
    """

    def __init__(self, angle_deg, threshold, now, slew_deg_s=SLEW_DEG_S, stall_samples=STALL_SAMPLES,
                 settle_deg=SETTLE_DEG):
        self.slew, self.stall_samples, self.settle = slew_deg_s, stall_samples, settle_deg
        self.target = self.setpoint = self.angle = float(angle_deg)
        self.threshold = threshold
        self.load = 0.0
        self.stalled = False
        self.stall_dir = 0              # direction of the motion that the last load stop ended
        self.over = 0                   # consecutive samples above the threshold
        self.hold_dir = 0               # the hold after a stop: the stopped motion's direction, or 0
        self.hold_limit = 0.0           # the stop angle: the hold never steps in past it
        self.last = now

    def command(self, target_deg, threshold, now):
        """Start a motion to ``target_deg``; ``threshold`` None keeps the present one."""
        self.advance(now)
        if threshold is not None:
            self.threshold = threshold
        self.target = float(target_deg)
        self.stalled = False
        self.over = 0
        self.hold_dir = 0

    def direction(self):
        """+1 closing, -1 opening, 0 still: the set-point's way, then the fingers' until they settle.

        A stopped motion is still (0): its set-point stays past the contact, where the fingers cannot go.
        """
        if self.stalled or self.hold_dir:
            return 0
        gap = self.target - (self.setpoint if self.setpoint != self.target else self.angle)
        if self.setpoint == self.target and abs(gap) <= self.settle:
            return 0
        return (gap > 0) - (gap < 0)

    def advance(self, now):
        """Move the set-point toward the target by the slew over the time since the last call; return it."""
        dt = max(0.0, now - self.last)             # a clock that jumps back (a new simulation) moves nothing
        self.last = now
        if self.hold_dir:
            return self.setpoint                   # the hold moves it, on the load
        gap = self.target - self.setpoint
        step = self.slew * dt
        self.setpoint = self.target if abs(gap) <= step else self.setpoint + math.copysign(step, gap)
        return self.setpoint

    def sample(self, load, angle_deg, now):
        """A new joint state: the load (≥ 0) and the measured angle. Returns True when it moved the
        set-point itself (a stop, or the hold)."""
        self.advance(now)
        self.load, self.angle = load, angle_deg
        if self.hold_dir:
            return self._hold(load)
        direction = self.direction()
        if load > self.threshold:
            if direction != 0 and direction != -self.stall_dir:
                self.over += 1
                if self.over >= self.stall_samples:
                    self.hold_dir = self.stall_dir = direction
                    self.hold_limit = self.setpoint
                    self.over = 0
                    return True
            else:
                self.over = 0
        else:
            self.over = 0
            if direction != 0:         # the fingers move and have left the obstacle of the last stop
                self.stall_dir = 0
        return False

    def _hold(self, load):
        """The firmware's rule 4 on one joint state: regulate the load to the threshold."""
        before = self.setpoint
        if load > self.threshold:
            step = min(HOLD_STEP_MAX_DEG, HOLD_STEP_IN_DEG + (load - self.threshold) / HOLD_NM_PER_DEG)
            lo, hi = RANGE_DEG
            backed = self.setpoint - self.hold_dir * step
            limit = self.hold_limit - self.hold_dir * HOLD_BACKOFF_MAX_DEG
            self.setpoint = max(backed, limit, lo) if self.hold_dir > 0 else min(backed, limit, hi)
            settled = self.setpoint == before                   # backed off as far as allowed
        else:
            settled = True
            if load + HOLD_BAND_NM < self.threshold and self.stalled:
                step_in = self.setpoint + self.hold_dir * HOLD_STEP_IN_DEG
                self.setpoint = min(step_in, self.hold_limit) if self.hold_dir > 0 else max(step_in, self.hold_limit)
        if settled:
            self.stalled = True
        if self.stalled:
            self.target = self.setpoint
        return self.setpoint != before

    @property
    def at_target(self):
        return not self.stalled and self.setpoint == self.target and abs(self.angle - self.target) <= self.settle


@dataclass(frozen=True)
class ServoState:
    """One sample of the firmware: angles in degrees, load and threshold in N·m, ``stamp`` the loop's time."""

    stamp: float
    command_seq: int
    target: float
    setpoint: float
    angle: float
    load: float
    threshold: float
    stalled: bool
    at_target: bool


class GripperServoController(Controller):
    """`SimServo` on one position joint, stepped by the loop; `command` is its WRITE."""

    type_name = "modbot_control/GripperServoController"
    ros_adapter = "modbot_control.controllers.gripper_servo_ros:GripperServoControllerRos"

    def __init__(self, name, hw, params, context=None):
        super().__init__(name, hw, params, context)
        joints = self.joint_list("joints")
        if len(joints) != 1 or "position" not in hw.interfaces(joints[0]):
            raise ControlError(f"controller '{name}': '/{name}/joints' must be one joint with a position "
                               f"interface, got {', '.join(joints)}")
        self.joint = joints[0]
        self.claims = {self.joint: "position"}
        self.slew = self._positive("slew_rate", SLEW_DEG_S)
        self.settle = self._positive("settle_angle", SETTLE_DEG)
        self.threshold = self._positive("current_threshold", DEFAULT_THRESHOLD_NM)
        self.stall_samples = self.param("stall_samples", STALL_SAMPLES)
        if isinstance(self.stall_samples, bool) or not isinstance(self.stall_samples, int) or self.stall_samples < 1:
            raise ControlError(f"controller '{name}': '/{name}/stall_samples' must be an integer >= 1, "
                               f"not {self.stall_samples!r}")
        self.frame_period = 1.0 / self._positive("sample_rate", SAMPLE_RATE)
        self._frame = None                       # number of the last frame (loop time / frame_period)
        self._since = 0.0                        # s since the last command taken, summed cycle by cycle
        self._commands = collections.deque()     # (seq, target deg, threshold): appended by any thread
        self.servo = None
        self.seq = 0
        self.publisher = None                    # callable(ServoState), set by the ROS adapter

    def _positive(self, key, default):
        value = self.param(key, default)
        if isinstance(value, bool) or not isinstance(value, Real) or not (math.isfinite(value) and value > 0):
            raise ControlError(f"controller '{self.name}': '/{self.name}/{key}' must be a positive number, "
                               f"not {value!r}")
        return float(value)

    def command(self, position, threshold=None, seq=0):
        """A WRITE: move to ``position`` (rad) and stop on a load above ``threshold`` (N·m; None keeps
        the present one). The loop takes it at its next cycle; a ControlError says why it is refused."""
        lim = self.hw.joints[self.joint].limits
        if not (isinstance(position, Real) and math.isfinite(position) and lim.lower <= position <= lim.upper):
            raise ControlError(f"controller '{self.name}': position {position!r} rad outside "
                               f"[{lim.lower:g}, {lim.upper:g}] rad")
        if threshold is not None and not (isinstance(threshold, Real) and math.isfinite(threshold) and threshold > 0):
            raise ControlError(f"controller '{self.name}': load threshold {threshold!r} N m must be positive")
        self._commands.append((seq, math.degrees(position), threshold))

    def starting(self, time):
        j = self.hw.joints[self.joint]
        self.servo = SimServo(math.degrees(j.position), self.threshold, time, self.slew, self.stall_samples,
                              self.settle)
        self._commands.clear()
        self._frame = None
        self._since = time

    def update(self, time, period):
        j, s = self.hw.joints[self.joint], self.servo
        frame = math.floor(time / self.frame_period + 1e-6)
        sampled, self._frame = frame != self._frame, frame
        self._since += period
        if sampled and self._commands:           # the first cycle of a frame: take the commands
            s.advance(self._since)
            self._since = 0.0                    # the servo's clock restarts (a jump back moves nothing),
            while self._commands:                # so its ramp sees the same float times whenever it came
                self.seq, target, threshold = self._commands.popleft()
                s.command(target, threshold, 0.0)
        if sampled:
            s.sample(abs(j.effort), math.degrees(j.position), self._since)
        else:
            s.advance(self._since)
        j.set_command("position", math.radians(s.setpoint))
        if sampled and self.publisher is not None:
            self.publisher(ServoState(time, self.seq, s.target, s.setpoint, math.degrees(j.position), abs(j.effort),
                                      s.threshold, s.stalled, s.at_target))
