"""Joint trajectories: the thesis' cubic (eqs. 3.58-3.64 with the errata's a3), quintic, splines."""
import doctest
import math

import numpy as np
import pytest

import modbot_kdl.trajectory
from modbot_kdl.trajectory import (cubic_coefficients, cubic_spline, point_to_point, quintic_coefficients,
                                   sample)

THESIS_QF = [2 * math.pi, -math.pi / 2, -math.pi / 2]     # eqs. 3.55-3.57: 360°, -90°, -90° in 10 s


def poly(a, t, derivative=0):
    """Evaluate sum a_k t^k (or a derivative) with numpy's own polynomial code."""
    p = np.polynomial.Polynomial(a)
    return p.deriv(derivative)(t) if derivative else p(t)


def test_cubic_coefficients_are_eqs_3_61_to_3_64():
    q0, qf, qd0, qdf, tf = 0.3, -1.2, 0.4, -0.7, 2.5
    a = cubic_coefficients(q0, qf, qd0, qdf, tf)
    expected = [q0,                                                   # eq. 3.61
                qd0,                                                  # eq. 3.62
                3 * (qf - q0) / tf ** 2 - (2 * qd0 + qdf) / tf,       # eq. 3.63
                -2 * (qf - q0) / tf ** 3 + (qdf + qd0) / tf ** 2]     # eq. 3.64, errata's sign
    assert a == pytest.approx(expected, rel=1e-14)


def test_cubic_meets_its_boundary_conditions():
    q0, qf, qd0, qdf, tf = np.array([0.1, 2.0]), np.array([-0.5, 3.0]), np.array([1.0, -0.2]), np.array([0.3, 0.9]), 1.7
    a = cubic_coefficients(q0, qf, qd0, qdf, tf)
    assert a.shape == (4, 2)
    for j in range(2):
        assert poly(a[:, j], 0.0) == pytest.approx(q0[j]) and poly(a[:, j], tf) == pytest.approx(qf[j])
        assert poly(a[:, j], 0.0, 1) == pytest.approx(qd0[j]) and poly(a[:, j], tf, 1) == pytest.approx(qdf[j])


def test_printed_eq_3_64_misses_the_goal_when_the_start_velocity_is_not_zero():
    q0, qf, qd0, qdf, tf = 0.0, 1.0, 0.3, 0.8, 2.0
    a0, a1, a2, _ = cubic_coefficients(q0, qf, qd0, qdf, tf)
    a3_printed = -2 * (qf - q0) / tf ** 3 + (qdf - qd0) / tf ** 2
    assert abs(poly([a0, a1, a2, a3_printed], tf) - qf) > 0.5       # misses by 2 qd0 tf = 1.2 rad
    assert poly(cubic_coefficients(q0, qf, qd0, qdf, tf), tf) == pytest.approx(qf, abs=1e-12)


def test_thesis_trajectory_starts_and_ends_at_rest():
    traj = point_to_point([0.0, 0.0, 0.0], THESIS_QF, 10.0)
    start, mid, end = traj.evaluate(0.0), traj.evaluate(5.0), traj.evaluate(10.0)
    assert end.positions == pytest.approx(THESIS_QF, abs=1e-12)
    assert start.velocities == pytest.approx([0, 0, 0], abs=1e-12)
    assert end.velocities == pytest.approx([0, 0, 0], abs=1e-12)
    assert mid.velocities == pytest.approx(1.5 * np.array(THESIS_QF) / 10.0)      # cubic peak: 1.5 Δq/tf
    # A cubic cannot also rest in acceleration (errata on eqs. 3.55-3.57): ±6 Δq/tf² at the ends.
    assert start.accelerations == pytest.approx(6 * np.array(THESIS_QF) / 100.0)


def test_quintic_also_has_zero_end_accelerations():
    traj = point_to_point([0.0, 0.0, 0.0], THESIS_QF, 10.0, kind="quintic")
    for t in (0.0, 10.0):
        p = traj.evaluate(t)
        assert p.velocities == pytest.approx([0, 0, 0], abs=1e-12)
        assert p.accelerations == pytest.approx([0, 0, 0], abs=1e-12)
    assert traj.evaluate(10.0).positions == pytest.approx(THESIS_QF, abs=1e-12)


def test_quintic_meets_general_boundary_conditions():
    args = dict(q0=0.2, qf=-0.4, qd0=0.5, qdf=-0.1, qdd0=2.0, qddf=-1.0, tf=1.3)
    a = quintic_coefficients(**args)
    assert [poly(a, 0.0), poly(a, 0.0, 1), poly(a, 0.0, 2)] == pytest.approx([0.2, 0.5, 2.0])
    assert [poly(a, 1.3), poly(a, 1.3, 1), poly(a, 1.3, 2)] == pytest.approx([-0.4, -0.1, -1.0])


def test_spline_passes_the_waypoints_with_continuous_velocity_and_acceleration():
    W = np.array([[0.0, 0.0], [1.0, 2.0], [0.5, 1.0], [2.0, 0.0], [2.0, -1.0]])
    t = [0.0, 1.0, 3.0, 4.0, 6.5]
    traj = cubic_spline(W, t)
    for k in range(len(W)):
        assert traj.evaluate(t[k]).positions == pytest.approx(W[k], abs=1e-12)
    for k in range(1, len(W) - 1):     # both neighbouring polynomials agree at the inner waypoints
        left, right = traj.segments[k - 1].evaluate(t[k]), traj.segments[k].evaluate(t[k])
        assert left.positions == pytest.approx(right.positions, abs=1e-12)
        assert left.velocities == pytest.approx(right.velocities, abs=1e-12)
        assert left.accelerations == pytest.approx(right.accelerations, abs=1e-10)
    assert traj.evaluate(0.0).velocities == pytest.approx([0, 0])
    assert traj.evaluate(6.5).velocities == pytest.approx([0, 0])


def test_three_point_spline_has_the_textbook_middle_velocity():
    # Equal steps h, rest at both ends: 4 v1 / h = 3 (Δ0 + Δ1) / h², so v1 = 3 (q2 - q0) / (4 h).
    traj = cubic_spline([0.0, 1.0, 3.0], [0.0, 2.0, 4.0])
    assert traj.evaluate(2.0).velocities == pytest.approx([3 * 3.0 / 8.0])


def test_sample_steps_by_dt_and_ends_at_the_end():
    traj = point_to_point([0.0], [1.0], 1.05)
    points = sample(traj, 0.1)
    times = [p.time_from_start for p in points]
    assert times[:3] == pytest.approx([0.0, 0.1, 0.2]) and times[-1] == 1.05 and len(times) == 12
    assert points[-1].positions == pytest.approx([1.0])
    assert [p.time_from_start for p in sample(point_to_point([0.0], [1.0], 1.0), 0.25)] == pytest.approx(
        [0, 0.25, 0.5, 0.75, 1.0])


@pytest.mark.parametrize("call, message", [
    (lambda: point_to_point([0, 0], [1, 1], 0.0), "tf must be a finite duration > 0"),
    (lambda: point_to_point([0, 0], [1, 1], -2.0), "tf must be a finite duration > 0"),
    (lambda: point_to_point([0, 0], [1, 1, 1], 1.0), "qf has 3 values but q0 has 2"),
    (lambda: point_to_point([0, math.nan], [1, 1], 1.0), r"q0\[1\] is not finite"),
    (lambda: point_to_point([0], [1], 1.0, kind="linear"), "kind must be 'cubic' or 'quintic'"),
    (lambda: cubic_coefficients([0, 0], [1, 1], [0, 0, 0], 0.0, 1.0), "qd0 has 3 values"),
    (lambda: cubic_spline([[0], [1], [2]], [0.0, 1.0, 1.0]), r"times must increase strictly: times\[2\]"),
    (lambda: cubic_spline([[0], [1], [2]], [0.0, 1.0]), "times has 2 values but there are 3 waypoints"),
    (lambda: cubic_spline([[0], [math.inf]], [0.0, 1.0]), "waypoint 1 is not finite"),
    (lambda: sample(point_to_point([0], [1], 1.0), 0.0), "dt must be a finite step > 0"),
    (lambda: point_to_point([0], [1], 1.0).evaluate(1.5), "outside the trajectory's"),
])
def test_bad_input_is_refused_by_name(call, message):
    with pytest.raises(ValueError, match=message):
        call()


def test_docstring_examples():
    assert doctest.testmod(modbot_kdl.trajectory, optionflags=doctest.ELLIPSIS).failed == 0
