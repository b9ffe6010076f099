"""Body-guidance synthesis of the gripper's four-bar finger (thesis §2.3.1, eqs. 2.7-2.39).

The finger's four-bar is split into two dyads (Fig. 2.9): ground l1 + rocker l4 and crank l2 +
coupler l3, each of which must reach the precision point P_i = (x, y) with its second link at the
prescribed angle (θ4 for the first dyad, θ3 for the second). Two poses fix each dyad's two lengths
through a linear system (eq. 2.20). Lengths in metres, angles in radians. The four-bar's position
analysis lives with the gripper module in ``modbot_description.fourbar``.
"""
import math
from typing import NamedTuple

import numpy as np


class LinkLengths(NamedTuple):
    """The finger's link lengths (m): l1 ground, l2 crank, l3 coupler, l4 rocker."""

    l1: float
    l2: float
    l3: float
    l4: float


def synthesize_dyad(points, angles):
    """Two-position dyad synthesis (eqs. 2.13-2.23, identically 2.29-2.39).

    ``points`` are the precision points P_i = (x, y), ``angles`` the prescribed angle of the dyad's
    second link at each. Solves ``p1 + |P_i|² p2 = Px cos θ + Py sin θ`` (eq. 2.20) and returns the
    link lengths ``(first, second)`` = ``(sqrt(l² − 2 p1 l), l = 1/(2 p2))`` (eqs. 2.22-2.23).

    >>> P = [(-0.01998, 0.02005), (0.00236, 0.04036)]
    >>> [round(l, 6) for l in synthesize_dyad(P, [3.0018, 1.6158])]   # l1, l4
    [0.017103, 0.023627]
    """
    (x1, y1), (x2, y2) = points
    r1, r2 = x1 * x1 + y1 * y1, x2 * x2 + y2 * y2
    # det of eq. 2.20's matrix [[1, |P1|²], [1, |P2|²]]: zero when both points are equally far from the pivot
    if abs(r2 - r1) <= 1e-9 * max(r1, r2, 1e-12):
        raise ValueError("the precision points are equally far from the pivot: eq. 2.20 is singular "
                         "(choose poses at different distances)")
    A = np.array([[1.0, r1], [1.0, r2]])
    b = np.array([px * math.cos(t) + py * math.sin(t) for (px, py), t in zip(points, angles)])
    p1, p2 = np.linalg.solve(A, b)
    if p2 <= 0:
        raise ValueError(f"these precision poses give a negative link length "
                         f"(eq. 2.22: l = 1/(2 p2) with p2 = {p2:.6g})")
    second = 1.0 / (2.0 * p2)
    # l² − 2 p1 l equals |P_i − l e^{iθ_i}|² at both poses, so it is ≥ 0 up to rounding: zero means
    # a zero-length first link (the second link's end on the pivot); below zero, an imaginary one.
    first_sq = second * second - 2.0 * p1 * second
    if first_sq <= 1e-24:
        raise ValueError(f"these precision poses give a zero or imaginary link length "
                         f"(eq. 2.23: l² − 2 p1 l = {first_sq:.3g} m²)")
    return math.sqrt(first_sq), second


def _pose(p, name):
    try:
        values = [float(v) for v in p]
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be four numbers (x, y, theta3, theta4), got {p!r}") from None
    if len(values) != 4:
        raise ValueError(f"{name} must be four numbers (x, y, theta3, theta4), got {len(values)}")
    if not all(map(math.isfinite, values)):
        raise ValueError(f"{name} = {values} must be finite")
    return values


def gripper_link_lengths(p1, p2):
    """Link lengths l1..l4 of the finger through precision poses p1, p2 (eqs. 2.7-2.39).

    Each pose is ``(x, y, theta3, theta4)``: the fingertip point P (m) in the mechanism plane, the
    coupler angle θ3 and the rocker angle θ4 (rad). The ground/rocker dyad (l1, l4) follows from
    θ4 (eqs. 2.7-2.23), the crank/coupler dyad (l2, l3) from θ3 (eqs. 2.24-2.39). Raises
    ValueError for poses equally far from the crank pivot (eq. 2.20 singular) or that give a
    negative or zero length.

    >>> [round(l, 5) for l in gripper_link_lengths((-0.01998, 0.02005, 0, 3.0018), (0.00236, 0.04036, 0, 1.6158))]
    [0.0171, 0.04352, 0.01865, 0.02363]
    """
    poses = [_pose(p1, "p1"), _pose(p2, "p2")]
    points = [(x, y) for x, y, _, _ in poses]
    l1, l4 = synthesize_dyad(points, [th4 for _, _, _, th4 in poses])
    l2, l3 = synthesize_dyad(points, [th3 for _, _, th3, _ in poses])
    return LinkLengths(l1, l2, l3, l4)
