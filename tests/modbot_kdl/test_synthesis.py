"""Gripper four-bar synthesis (thesis §2.3.1, eqs. 2.7-2.39)."""
import cmath
import doctest

import pytest

import modbot_kdl.synthesis
from modbot_kdl.synthesis import gripper_link_lengths, synthesize_dyad

P = [(-0.01998, 0.02005), (0.00236, 0.04036)]       # errata's reading of P1, P2
P1, P2 = (-0.01998, 0.02005, 0.0, 3.0018), (0.00236, 0.04036, 0.0, 1.6158)
PRINTED = (0.0171024, 0.0435236, 0.0186503, 0.0236277)   # l1..l4 as printed in §2.3.1


def test_synthesis_reproduces_the_printed_link_lengths():
    l1, l4 = synthesize_dyad(P, [3.0018, 1.6158])       # eqs. 2.13-2.23
    l2, l3 = synthesize_dyad(P, [0.0, 0.0])             # eqs. 2.29-2.39
    assert (l1, l2, l3, l4) == pytest.approx(PRINTED, abs=4e-7)


def test_gripper_link_lengths_from_the_thesis_poses():
    lengths = gripper_link_lengths(P1, P2)
    assert tuple(lengths) == pytest.approx(PRINTED, abs=1e-6)
    assert lengths.l2 == lengths[1]


def test_both_dyads_close_at_both_poses():
    # The vector loops of eqs. 2.7 and 2.24: the first link must span from the pivot to the point
    # where the second link starts, with the same length at both poses.
    l1, l2, l3, l4 = gripper_link_lengths(P1, P2)
    for x, y, th3, th4 in (P1, P2):
        p = complex(x, y)
        assert abs(p - l4 * cmath.exp(1j * th4)) == pytest.approx(l1, abs=1e-12)
        assert abs(p - l3 * cmath.exp(1j * th3)) == pytest.approx(l2, abs=1e-12)


def test_poses_equally_far_from_the_pivot_are_refused():
    with pytest.raises(ValueError, match="equally far from the pivot: eq. 2.20 is singular"):
        gripper_link_lengths((0.03, 0.0, 0.0, 1.0), (0.0, 0.03, 0.0, 2.0))


def test_poses_giving_a_negative_length_are_refused():
    # b1 = +0.02, b2 = -0.03 in eq. 2.20 make p2 < 0, i.e. l = 1/(2 p2) < 0.
    with pytest.raises(ValueError, match="negative link length"):
        synthesize_dyad([(0.02, 0.0), (0.03, 0.0)], [0.0, 3.141592653589793])


@pytest.mark.parametrize("bad, message", [((0.0, 0.01, 0.0), "four numbers"), ((0.0, "a", 0.0, 1.0), "four numbers"),
                                          ((0.0, float("nan"), 0.0, 1.0), "must be finite")])
def test_malformed_poses_are_named(bad, message):
    with pytest.raises(ValueError, match=f"p2.*{message}"):
        gripper_link_lengths(P1, bad)


def test_docstring_examples():
    assert doctest.testmod(modbot_kdl.synthesis).failed == 0
