"""The gripper's four-bar: the position analysis built on §2.3.1's synthesis."""
import cmath
import math

import numpy as np
import pytest

from modbot_description import GripperKinematics, load_library

PARAMS = load_library().gripper.fourbar
P = [(-0.01998, 0.02005), (0.00236, 0.04036)]       # errata's reading of P1, P2


def test_the_two_poses_agree_on_the_ground_link():
    kin = GripperKinematics(PARAMS)
    a, b = kin.ground_angles
    assert abs(a - b) < 1e-3            # l1 really is one fixed link through both poses


@pytest.fixture(scope="module")
def kin():
    return GripperKinematics(PARAMS)


def test_loop_closes_over_the_servo_range(kin):
    fb = kin.fourbar
    for s in np.linspace(0, 180, 37):
        th3, th4, B, C = fb.solve(kin.crank_angle(s))
        assert abs(C - B) == pytest.approx(fb.l3, abs=1e-12)
        assert abs(C - fb.D) == pytest.approx(fb.l4, abs=1e-12)
        assert cmath.phase(C - B) == pytest.approx(th3) and cmath.phase(C - fb.D) == pytest.approx(th4)


def test_passes_through_the_precision_poses(kin):
    th3, th4, _, C = kin.fourbar.solve(kin.crank_closed)
    assert (C.real, C.imag) == pytest.approx(P[1], abs=2e-6)       # the lengths are printed to 0.1 µm
    assert (th3, th4) == pytest.approx((0.0, 1.6158), abs=2e-4)     # theta1 is the two poses' mean
    # P1 lies 0.4° of crank from a toggle position, where the 3.5e-4 rad spread of the two poses'
    # ground angles moves C by about 2e-5 m.
    th3, th4, _, C = kin.fourbar.solve(kin.crank_open)
    assert (C.real, C.imag) == pytest.approx(P[0], abs=5e-5)
    assert (th3, th4) == pytest.approx((0.0, 3.0018), abs=2e-3)


def test_opening_falls_monotonically_from_open_to_closed(kin):
    widths = [kin.opening(s) for s in np.linspace(0, 180, 181)]
    assert all(b < a for a, b in zip(widths, widths[1:]))
    assert widths[0] == pytest.approx(2 * (P[1][0] - P[0][0]), abs=1e-4)   # ~44.7 mm
    assert widths[-1] == pytest.approx(0.0, abs=1e-9)


def test_inverse_opening_round_trips(kin):
    for s in (0.0, 12.5, 45.0, 90.0, 133.0, 180.0):
        assert kin.servo_for_opening(kin.opening(s)) == pytest.approx(s, abs=1e-5)


def test_fingers_mirror_each_other(kin):
    for s in (0.0, 70.0, 180.0):
        left, right = kin.fingertips(s)
        assert right == pytest.approx(left * np.array([-1, -1, 1]))
        angles = kin.joint_angles(s)
        assert angles["base_ll2_joint"] == angles["base_rl2_joint"]


def test_joint_angles_are_zero_at_the_open_reference(kin):
    assert all(abs(v) < 1e-12 for v in kin.joint_angles(0.0).values())
    closed = kin.joint_angles(180.0)
    assert closed["base_ll2_joint"] == pytest.approx(kin.crank_closed - kin.crank_open)


def test_out_of_range_requests_are_refused(kin):
    with pytest.raises(ValueError, match="outside the gripper's range"):
        kin.opening(200.0)
    with pytest.raises(ValueError, match="outside the gripper's range"):
        kin.servo_for_opening(0.08)
    with pytest.raises(ValueError, match="outside"):
        kin.opening(math.nan)
