"""Unit conversions of the MX-64 registers against the e-Manual's worked examples."""
import doctest
import math

import pytest
from hypothesis import given, strategies as st

from modbot_control.dxl import control_table, emulator, protocol, tuning
from modbot_control.dxl import units as u
from modbot_control.dxl.control_table import MX64_P1, MX64_P2

RPM = 2 * math.pi / 60


def test_position_centre_and_quarter_turns():
    assert u.ticks_to_rad(2048) == 0.0
    assert u.ticks_to_rad(0) == pytest.approx(-math.pi)
    assert u.ticks_to_rad(3072) == pytest.approx(math.pi / 2)
    assert u.rad_to_ticks(-math.pi / 2) == 1024
    assert math.degrees(u.RAD_PER_TICK) == pytest.approx(0.088, abs=2e-4)     # "0.088° per tick"


@given(st.integers(-1_048_575, 1_048_575))
def test_position_round_trip(ticks):
    assert u.rad_to_ticks(u.ticks_to_rad(ticks)) == ticks


@pytest.mark.parametrize("raw, size, value", [(0xFFFF, 2, -1), (0x8000, 2, -32768), (0x7FFF, 2, 32767),
                                              (0xFFFFFFFF, 4, -1), (0xFFFFFF9C, 4, -100), (0xA6, 4, 166)])
def test_signed_casts_of_unsigned_reads(raw, size, value):
    assert u.to_signed(raw, size) == value
    assert u.to_unsigned(value, size) == raw


@given(st.integers(-2 ** 31, 2 ** 31 - 1))
def test_signed_cast_round_trip(value):
    assert u.to_signed(u.to_unsigned(value, 4), 4) == value


def test_unsigned_rejects_values_that_do_not_fit():
    with pytest.raises(ValueError):
        u.to_unsigned(70000, 2)


def test_p1_moving_speed_examples():
    # e-Manual MX-64 Moving Speed: 300 → about 34.2 rpm, 1023 → about 116.62 rpm
    assert u.p1_speed_to_rad_s(300) / RPM == pytest.approx(34.2)
    assert u.p1_speed_to_rad_s(1023) / RPM == pytest.approx(116.62, abs=0.01)
    # Present Speed: 300 → about 34.33 rpm CCW; bit 10 set = CW
    assert u.p1_speed_to_rad_s(300) / RPM == pytest.approx(34.33, rel=5e-3)
    assert u.p1_speed_to_rad_s(1024 + 300) == -u.p1_speed_to_rad_s(300)
    assert u.p1_speed_to_rad_s(1024) == 0.0            # 0 and 1024 are equal


def test_p1_wheel_and_joint_speed_encoding():
    assert u.rad_s_to_p1_wheel_speed(-1.0) == 1024 + round(1.0 / u.P1_SPEED_UNIT)
    assert u.rad_s_to_p1_wheel_speed(100.0) == 1023                    # saturated, CCW
    assert u.rad_s_to_p1_joint_speed(0.0) == 0                        # 0 = no speed bound
    assert u.rad_s_to_p1_joint_speed(math.inf) == 0
    assert u.rad_s_to_p1_joint_speed(1e-4) == 1                       # a tiny bound is not "unbounded"


@given(st.floats(-12.0, 12.0))
def test_p1_wheel_speed_round_trip_within_half_a_unit(v):
    assert abs(u.p1_speed_to_rad_s(u.rad_s_to_p1_wheel_speed(v)) - v) <= u.P1_SPEED_UNIT / 2 + 1e-12


def test_p1_load_is_sign_magnitude_tenths_of_a_percent():
    assert u.p1_load_to_fraction(512) == pytest.approx(0.512)          # "512: about 50 % CCW"
    assert u.p1_load_to_fraction(1024 + 512) == pytest.approx(-0.512)
    assert u.fraction_to_p1_load(-0.25) == 1024 + 250


def test_p1_current_example():
    assert u.p1_current_to_amp(2148) == pytest.approx(0.45)            # e-Manual: 2148 → 450 mA
    assert u.amp_to_p1_current(-0.45) == 1948


def test_p2_velocity_unit():
    assert u.p2_velocity_to_rad_s(1) == pytest.approx(0.0239809, rel=1e-5)   # 0.229 rpm
    assert u.rad_s_to_p2_velocity(u.p2_velocity_to_rad_s(-435)) == -435


def test_p2_current_unit_is_3_36_mA_for_the_mx64():
    assert u.p2_current_to_amp(1) == pytest.approx(3.36e-3)
    assert u.p2_current_to_amp(MX64_P2["current_limit"].initial) == pytest.approx(6.52, abs=0.01)
    assert u.amp_to_p2_current(-1.0) == -298


def test_return_delay_and_wire_time():
    assert u.return_delay_to_s(MX64_P2["return_delay_time"].initial) == pytest.approx(500e-6)
    assert u.s_to_return_delay(500e-6) == 250
    with pytest.raises(ValueError):
        u.s_to_return_delay(1e-3)
    assert u.wire_time(10, 1_000_000) == pytest.approx(100e-6)


def test_baud_rate_codes():
    assert u.p1_baud(1) == 1_000_000 and u.p1_baud(3) == 500_000 and u.p1_baud(250) == 2_250_000
    assert u.p1_baud_code(57600) == MX64_P1["baud_rate"].initial == 34      # factory 57 600
    assert u.p1_baud_code(115200) == 16
    assert u.p2_baud(MX64_P2["baud_rate"].initial) == 57600
    assert u.p2_baud_code(1_000_000) == 3
    with pytest.raises(ValueError):
        u.p2_baud_code(500_000)
    with pytest.raises(ValueError):
        u.p1_baud_code(4_000_000)


def test_p1_gains_map_to_equal_2_0_gains():
    g = u.p1_gains_to_p2(32, 0, 0)                                     # factory P = 32: Kp = 4
    assert g["position_p"] / 128 == pytest.approx(32 / 8)


@given(st.floats(-10, 10), st.floats(-3, 3), st.sampled_from([1, -1]))
def test_joint_map_round_trip(q, offset, direction):
    m = u.JointMap(offset, direction)
    assert m.joint_position(m.servo_angle(q)) == pytest.approx(q, abs=1e-9)
    assert m.joint_rate(m.servo_rate(0.7)) == pytest.approx(0.7)


def test_joint_map_reversed_servo():
    m = u.JointMap(zero_offset=0.5, direction=-1)
    assert m.joint_position(0.5) == 0.0
    assert m.joint_position(0.6) == pytest.approx(-0.1)
    with pytest.raises(ValueError):
        u.JointMap(0.0, 2)


@pytest.mark.parametrize("module", [u, control_table, protocol, emulator, tuning], ids=lambda m: m.__name__)
def test_docstring_examples_hold(module):
    result = doctest.testmod(module)
    assert result.attempted > 0 and result.failed == 0
