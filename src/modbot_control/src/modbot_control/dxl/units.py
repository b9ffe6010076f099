"""DYNAMIXEL MX-64 register units ↔ SI: every conversion of the dxl package, in one place.

Sources: e-Manual MX-64 (Protocol 1.0, model 310) and MX-64(2.0) (Protocol 2.0, model 311)
control tables; hw_style_anchors.md §1.2 for what other drivers do.

- Position: 4096 ticks per turn, 2048 = 0 rad, counter-clockwise positive (both protocols).
- Velocity: 0.114 rpm per unit for 1.0 Moving Speed and Present Speed (the e-Manual's "about
  0.11 rpm" for Present Speed is the same unit: its example 300 → 34.33 rpm is 0.1144 rpm),
  sign-magnitude with bit 10 = clockwise; 0.229 rpm per unit, int32 two's complement, on 2.0.
- Current: about 3.36 mA per unit, int16, on MX-64(2.0) (not the 2.69 mA of other X models);
  4.5 mA per unit around 2048 for the 1.0 Current register.
- Load (1.0): 0.1 % of the maximum torque per unit, sign-magnitude with bit 10 = clockwise.
- Return Delay Time: 2 µs per unit (factory 250 = 500 µs).

Raw reads come back unsigned from the SDK: cast them with ``to_signed`` before converting.

>>> ticks_to_rad(3072)                       # a quarter turn counter-clockwise of centre
1.5707963267948966
>>> round(p2_current_to_amp(to_signed(0xFF9C, 2)), 4)   # -100 units
-0.336
"""
import math
from dataclasses import dataclass

TICKS_PER_REV = 4096
CENTER_TICK = 2048
RAD_PER_TICK = 2.0 * math.pi / TICKS_PER_REV
RAD_S_PER_RPM = 2.0 * math.pi / 60.0
P1_SPEED_UNIT = 0.114 * RAD_S_PER_RPM        # rad/s per Moving Speed / Present Speed unit
P2_VELOCITY_UNIT = 0.229 * RAD_S_PER_RPM     # rad/s per Goal/Present/Profile Velocity unit
P2_CURRENT_UNIT = 3.36e-3                    # A per Goal/Present Current unit (MX-64(2.0))
P1_CURRENT_UNIT = 4.5e-3                     # A per unit of Current(68) and Goal Torque(71)
P1_CURRENT_ZERO = 2048                       # Current(68) at zero current
LOAD_UNIT = 1e-3                             # fraction of maximum torque per Present Load unit
RETURN_DELAY_UNIT = 2e-6                     # s per Return Delay Time unit
DIRECTION_BIT = 0x400                        # bit 10 of the 1.0 sign-magnitude values
MAGNITUDE_MASK = 0x3FF
BITS_PER_BYTE_ON_WIRE = 10                   # start + 8 data + stop bit

P2_BAUD_RATES = {0: 9600, 1: 57600, 2: 115200, 3: 1_000_000, 4: 2_000_000, 5: 3_000_000,
                 6: 4_000_000, 7: 4_500_000}
P1_HIGH_BAUD_RATES = {250: 2_250_000, 251: 2_500_000, 252: 3_000_000}


def to_signed(raw, size):
    """Two's-complement value of an unsigned ``size``-byte register read."""
    bits = 8 * size
    raw &= (1 << bits) - 1
    return raw - (1 << bits) if raw & (1 << (bits - 1)) else raw


def to_unsigned(value, size):
    """The unsigned ``size``-byte pattern of a signed value (what goes on the wire)."""
    bits = 8 * size
    if not -(1 << (bits - 1)) <= value < (1 << bits):
        raise ValueError(f"{value} does not fit in {size} byte(s)")
    return value & ((1 << bits) - 1)


def clamp(value, low, high):
    return low if value < low else high if value > high else value


# position (both protocols) ---------------------------------------------------------------
def ticks_to_rad(ticks):
    """Servo angle (rad) of a position value; 2048 is 0 rad."""
    return (ticks - CENTER_TICK) * RAD_PER_TICK


def rad_to_ticks(angle):
    """Nearest position value of a servo angle (rad)."""
    return int(round(angle / RAD_PER_TICK)) + CENTER_TICK


# sign-magnitude (Protocol 1.0 speed, load, goal torque) -----------------------------------
def sign_magnitude_decode(raw):
    """Signed value of a 1.0 sign-magnitude register: bits 0-9 magnitude, bit 10 = clockwise (<0)."""
    magnitude = raw & MAGNITUDE_MASK
    return -magnitude if raw & DIRECTION_BIT else magnitude


def sign_magnitude_encode(value):
    """The 1.0 sign-magnitude register value of a signed integer, magnitude saturated at 1023."""
    magnitude = min(abs(int(value)), MAGNITUDE_MASK)
    return magnitude | DIRECTION_BIT if value < 0 else magnitude


# Protocol 1.0 speed, load and current -----------------------------------------------------
def p1_speed_to_rad_s(raw):
    """Present Speed (or wheel-mode Moving Speed) → rad/s."""
    return sign_magnitude_decode(raw) * P1_SPEED_UNIT


def rad_s_to_p1_wheel_speed(velocity):
    """Wheel-mode Moving Speed for a signed velocity (rad/s), saturated at 1023 units."""
    return sign_magnitude_encode(int(round(velocity / P1_SPEED_UNIT)))


def rad_s_to_p1_joint_speed(speed):
    """Joint-mode Moving Speed for a speed bound (rad/s); 0 (or ≤ 0, or inf) = no bound."""
    if not (speed > 0 and math.isfinite(speed)):
        return 0
    return clamp(int(round(speed / P1_SPEED_UNIT)), 1, MAGNITUDE_MASK)


def p1_load_to_fraction(raw):
    """Present Load → signed fraction of the maximum torque (an estimate, e-Manual)."""
    return sign_magnitude_decode(raw) * LOAD_UNIT


def fraction_to_p1_load(fraction):
    return sign_magnitude_encode(int(round(fraction / LOAD_UNIT)))


def p1_current_to_amp(raw):
    """Current(68) → A: I = 4.5 mA · (value − 2048)."""
    return (raw - P1_CURRENT_ZERO) * P1_CURRENT_UNIT


def amp_to_p1_current(current):
    return clamp(int(round(current / P1_CURRENT_UNIT)) + P1_CURRENT_ZERO, 0, 4095)


def p1_goal_torque_to_amp(raw):
    """Goal Torque(71), sign-magnitude in 4.5 mA units → A."""
    return sign_magnitude_decode(raw) * P1_CURRENT_UNIT


def p1_gains_to_p2(p, i, d):
    """1.0 joint-mode P/I/D registers as 2.0 position gain registers of equal gain.

    1.0: Kp = P/8, Ki = I·1000/2048, Kd = D·4/1000; 2.0: Kp = P/128, Ki = I/65536, Kd = D/16
    (e-Manual PID pages), so the 2.0 registers are 16·P, 32000·I and 0.064·D.
    """
    return {"position_p": p * 16.0, "position_i": i * 32000.0, "position_d": d * 0.064}


# Protocol 2.0 velocity and current --------------------------------------------------------
def p2_velocity_to_rad_s(value):
    """Signed Goal/Present Velocity → rad/s."""
    return value * P2_VELOCITY_UNIT


def rad_s_to_p2_velocity(velocity):
    return int(round(velocity / P2_VELOCITY_UNIT))


def p2_current_to_amp(value):
    """Signed Goal/Present Current → A."""
    return value * P2_CURRENT_UNIT


def amp_to_p2_current(current):
    return int(round(current / P2_CURRENT_UNIT))


# bus timing -------------------------------------------------------------------------------
def return_delay_to_s(raw):
    return raw * RETURN_DELAY_UNIT


def s_to_return_delay(seconds):
    """Return Delay Time register for a delay in seconds (0-254 units of 2 µs)."""
    raw = int(round(seconds / RETURN_DELAY_UNIT))
    if not 0 <= raw <= 254:
        raise ValueError(f"return delay {seconds * 1e6:g} µs is outside 0-508 µs")
    return raw


def wire_time(nbytes, baud):
    """Seconds to send ``nbytes`` at ``baud`` (8N1: 10 bits per byte)."""
    return nbytes * BITS_PER_BYTE_ON_WIRE / baud


def p1_baud(code):
    """bps of a 1.0 Baud Rate register value: 2 Mbps/(value + 1), or the 250-252 table."""
    if code in P1_HIGH_BAUD_RATES:
        return P1_HIGH_BAUD_RATES[code]
    return 2_000_000 / (code + 1)


def p1_baud_code(bps):
    """The 1.0 Baud Rate value whose rate is within 3 % of ``bps`` (UART tolerance)."""
    for code, rate in P1_HIGH_BAUD_RATES.items():
        if rate == bps:
            return code
    code = int(round(2_000_000 / bps)) - 1
    if not 0 <= code <= 249 or abs(p1_baud(code) - bps) > 0.03 * bps:
        raise ValueError(f"an MX-64 on Protocol 1.0 cannot run at {bps} bps")
    return code


def p2_baud(code):
    return P2_BAUD_RATES[code]


def p2_baud_code(bps):
    for code, rate in P2_BAUD_RATES.items():
        if rate == bps:
            return code
    raise ValueError(f"an MX-64(2.0) cannot run at {bps} bps; rates: "
                     + ", ".join(str(r) for r in P2_BAUD_RATES.values()))


# joint calibration ------------------------------------------------------------------------
@dataclass(frozen=True)
class JointMap:
    """Servo frame ↔ joint frame: q = direction·(θ − zero_offset), θ the servo angle (rad, 0 at 2048).

    ``zero_offset`` is the servo angle at joint zero; ``direction`` is +1 or −1 (a servo mounted
    the other way round). Velocities and efforts only change sign.
    """
    zero_offset: float = 0.0
    direction: int = 1

    def __post_init__(self):
        if self.direction not in (1, -1):
            raise ValueError(f"direction must be 1 or -1, got {self.direction!r}")
        if not math.isfinite(self.zero_offset):
            raise ValueError(f"zero offset must be finite, got {self.zero_offset!r}")

    def joint_position(self, servo_angle):
        return self.direction * (servo_angle - self.zero_offset)

    def servo_angle(self, q):
        return self.direction * q + self.zero_offset

    def joint_rate(self, servo_value):
        """Velocity or effort in the joint frame."""
        return self.direction * servo_value

    servo_rate = joint_rate
