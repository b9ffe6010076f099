"""The pick-and-place cell of the demo (thesis §7.1.7): where A and B are, what stands there, the
taught points and the program. Pure geometry (no ROS); demo_ros.py builds it on the live graph.

thesis_3dof has three joints, so its tip reaches positions, not orientations; with q3 = q2 − π/2
the tcp's approach axis points straight down and the fingers close along the world y axis (x at
B, a quarter turn of joint 1 away). Moving q2 and q3 together keeps the fingers vertical, so the
approach and the lift are PTP motions along that one-parameter family (a PTP interpolates the
joints linearly), which LIN on a 3-DOF arm could not promise (its position-only IK lets the
fingers tilt).

The object is an eraser-shaped box, 30 × 24 × 12 mm (x × y × z, 24 mm between the fingers) and
10 g (``BOX``, ``BOX_MASS``; a 40 mm block swung in the fingers, docs/RESULTS.md). It is fed at
A into a **nest**, the way a fixture locates a part: four static plates slope up and out at
``NEST_ANGLE`` from the resting box's lower edges, so a box dropped in with a feed error slides
down them to the centre (its friction on the plates, ``NEST_FRICTION`` × 1.0, is
below tan ``NEST_ANGLE``). B is a flat pedestal of friction 1.0.
The fingertips pinch the box's upper edges (they meet at the tcp when closed), so the box stands
with its top ``TOP_ABOVE_TCP`` above the tcp; closing pulls it ``GRASP_SINK`` down.
"""
import math
from dataclasses import dataclass
from typing import Dict, List, Tuple

import numpy as np

JOINTS = ("joint1", "joint2", "joint3")
Q2_PICK = 0.8                       # rad: q at A is (0, Q2_PICK, Q2_PICK − π/2), tcp ≈ (0.19, 0, 0.164) m
PLACE_TURN = math.pi / 2            # rad of joint 1 from A to B
APPROACH = 0.35                     # rad taken off q2 and q3 above A and B: the tcp ≈ 3.2 cm higher
HOME = (math.pi / 4, 0.2, 0.2 - math.pi / 2)
BOX = (0.030, 0.024, 0.012)         # m, x y z at A
BOX_MASS = 0.01                     # kg
BOX_FRICTION = 1.0
TOP_ABOVE_TCP = 0.0025              # m
GRASP_SINK = 0.002                  # m the closing fingertips pull the box down (1.8 mm measured)
PLACE_DROP = 0.0005                 # m between the held box and the pedestal when the fingers open
NEST_ANGLE = math.radians(30.0)     # the nest's slopes: below the 43° at which the lift leaves A
NEST_PLATE = (0.012, 0.060, 0.010)  # m: a plate's length up the slope, width, thickness
NEST_INSET = 0.002                  # m a plate reaches in under the box past the edge it touches
NEST_FRICTION = 0.1                 # PTFE-lined
PEDESTAL = (0.050, 0.050)           # m, the place pedestal's footprint
DROP = 0.001                        # m: a fed box starts this far above where it comes to rest

PROGRAM = """\
# modbot demo: one pick-and-place cycle (thesis §7.1.7). The object is fed at Pick between cycles.
GRIP OPEN;
PTP AbovePick VEL 80;
PTP Pick VEL 20;            // q2 and q3 together: the fingers come down vertically
WAIT 0.5;                   // let the arm settle before gripping: a grasp from a still arm repeats
GRIP CLOSE;
PTP AbovePick VEL 20;
PTP AbovePlace VEL 80;
PTP Place VEL 20;
WAIT 0.5;                   // let the arm settle before letting go
GRIP OPEN;
PTP AbovePlace VEL 20;
PTP Home VEL 80;
"""


@dataclass(frozen=True)
class Solid:
    """A static or dynamic box of the cell: size (m), centre (m), quaternion (x, y, z, w), mass (kg)."""
    name: str
    size: Tuple[float, float, float]
    centre: Tuple[float, float, float]
    orientation: Tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)
    mass: float = 0.0
    friction: float = 1.0


class Cell:
    """The cell for a robot model (modbot_kdl RobotModel with tip ``tcp``).

    ``points``: {name: q} of the taught points; ``fixtures``: the static solids (also the planning
    scene); ``pick``/``place``: where the box's centre rests at A and where it should come to rest
    at B.
    """

    def __init__(self, model):
        if tuple(model.joint_names) != JOINTS:
            raise ValueError(f"the demo cell is laid out for thesis_3dof's joints {JOINTS}, "
                             f"not {tuple(model.joint_names)}")
        self.model = model
        q_pick = np.array([0.0, Q2_PICK, Q2_PICK - math.pi / 2])
        q_place = q_pick + [PLACE_TURN, 0.0, 0.0]
        lift = np.array([0.0, APPROACH, APPROACH])
        self.points: Dict[str, np.ndarray] = {
            "Home": np.array(HOME), "AbovePick": q_pick - lift, "Pick": q_pick,
            "AbovePlace": q_place - lift, "Place": q_place}
        tcp_a, tcp_b = self.tcp(q_pick)[:3, 3], self.tcp(q_place)[:3, 3]
        top = tcp_a[2] + TOP_ABOVE_TCP
        self.pick = np.array([tcp_a[0], tcp_a[1], top - BOX[2] / 2])
        # the box hangs GRASP_SINK lower in the fingers than it stood at A; it is let go PLACE_DROP
        # above the pedestal (pressing it onto the pedestal would push the arm off the point)
        self.place = np.array([tcp_b[0], tcp_b[1], tcp_b[2] + TOP_ABOVE_TCP - GRASP_SINK - PLACE_DROP - BOX[2] / 2])
        self.fixtures: List[Solid] = self._nest(self.pick) + [self._pedestal(self.place)]

    def tcp(self, q):
        return self.model.fk(list(map(float, q)))

    @staticmethod
    def _nest(rest):
        """Four plates sloping up and out from the resting box's four lower edges: a box dropped in
        off-centre slides down them to the centre."""
        bottom = rest[2] - BOX[2] / 2
        c, s = math.cos(NEST_ANGLE), math.sin(NEST_ANGLE)
        plates = []
        for axis, name in ((0, "x"), (1, "y")):
            for side in (1, -1):
                along, normal = np.zeros(3), np.zeros(3)       # up the slope; the face's normal
                along[axis], along[2] = side * c, s
                normal[axis], normal[2] = -side * s, c
                edge = np.array([rest[0], rest[1], bottom])
                edge[axis] += side * BOX[axis] / 2
                centre = edge + along * (NEST_PLATE[0] / 2 - NEST_INSET) - normal * NEST_PLATE[2] / 2
                # the x pair turns about y (its x runs up the slope), the y pair about x (its y does)
                half = -side * NEST_ANGLE / 2 if axis == 0 else side * NEST_ANGLE / 2
                quaternion = (0.0, math.sin(half), 0.0, math.cos(half)) if axis == 0 else \
                    (math.sin(half), 0.0, 0.0, math.cos(half))
                size = NEST_PLATE if axis == 0 else (NEST_PLATE[1], NEST_PLATE[0], NEST_PLATE[2])
                plates.append(Solid(f"nest_{name}{'+' if side > 0 else '-'}", size, tuple(centre), quaternion,
                                    friction=NEST_FRICTION))
        return plates

    @staticmethod
    def _pedestal(rest):
        top = rest[2] - BOX[2] / 2
        return Solid("pedestal", (PEDESTAL[0], PEDESTAL[1], top), (rest[0], rest[1], top / 2))

    def fed_box(self, offset):
        """The box fed at A with a horizontal feed error ``offset`` (dx, dy) m, dropped from DROP."""
        dx, dy = offset
        # high enough that no lower edge starts inside a plate
        lift = max(abs(dx), abs(dy)) * math.tan(NEST_ANGLE) + DROP
        centre = self.pick + [dx, dy, lift]
        return Solid("box", BOX, tuple(centre), mass=BOX_MASS, friction=BOX_FRICTION)
