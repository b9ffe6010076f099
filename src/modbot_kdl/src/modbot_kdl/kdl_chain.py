"""URDF → KDL chain, the way ``kdl_parser`` does it in C++, for any serial URDF.

One KDL segment per actuated joint: its joint carries the URDF joint's origin and axis, its tip
frame is the joint's child link, and its inertia is that link's plus every link rigidly attached
to it (fixed joints folded in, side branches such as the gripper's fingers taken at their zero
pose), each URDF inertia moved to the link frame (centre of mass and rotation, as kdl_parser). A
last fixed segment leads to the tip link. ``link_offsets`` gives every chain link's pose in the
frame of the segment it rides on (−1 = the base), so all link poses follow from the segments'.

The chain is kept as ``SegmentSpec``s, the floats its KDL objects are made of, so that the PyKDL
chain (``KdlChain.chain``) and the compiled one of ``modbot_kdl._kdl`` (``KdlChain.tables``) are
built from the same numbers by the same library calls and compute bit-for-bit the same results.
"""
import math
from dataclasses import dataclass, field, replace
from typing import Dict, List, Tuple

import numpy as np
import PyKDL

from modbot_kdl.errors import ModelError

ACTUATED = ("revolute", "continuous", "prismatic")


@dataclass
class JointInfo:
    name: str
    type: str                # revolute / continuous / prismatic
    lower: float
    upper: float
    velocity: float
    effort: float


@dataclass(frozen=True)
class SegmentSpec:
    """One KDL segment, named after its tip link: its joint (``kind`` a PyKDL.Joint type, RotAxis,
    TransAxis or Fixed; origin and axis in the parent segment's tip frame, as KDL takes them), its
    tip frame (4x4), and its inertia as the terms (mass, centre of mass (3), rotational inertia at
    it: Ixx Iyy Izz Ixy Ixz Iyz) that KDL sums left to right."""
    name: str
    joint: str
    kind: int
    origin: Tuple[float, float, float]
    axis: Tuple[float, float, float]
    tip: np.ndarray
    inertia: Tuple[Tuple[float, ...], ...] = ()

    def kdl(self):
        """The PyKDL.Segment."""
        if self.kind == PyKDL.Joint.Fixed:
            joint = PyKDL.Joint(self.joint, PyKDL.Joint.Fixed)
        else:
            joint = PyKDL.Joint(self.joint, PyKDL.Vector(*self.origin), PyKDL.Vector(*self.axis), self.kind)
        inertia = PyKDL.RigidBodyInertia()
        for m, cx, cy, cz, *I in self.inertia:
            inertia = inertia + PyKDL.RigidBodyInertia(m, PyKDL.Vector(cx, cy, cz), PyKDL.RotationalInertia(*I))
        return PyKDL.Segment(self.name, joint, to_frame(self.tip), inertia)


@dataclass
class KdlChain:
    segments: List[SegmentSpec]
    joints: List[JointInfo]
    link_offsets: Dict[str, Tuple[int, np.ndarray]]    # link -> (segment index or -1, 4x4 offset)
    base_link: str
    tip_link: str
    chain: PyKDL.Chain = field(init=False, repr=False)

    def __post_init__(self):
        self.chain = PyKDL.Chain()
        for s in self.segments:
            self.chain.addSegment(s.kdl())

    def tables(self):
        """(segments, inertia_terms): the float64 rows ``modbot_kdl._kdl.Model`` builds the chain
        from, one per segment (kind, origin, axis, tip rotation row-major, tip position) and one
        per inertia term (segment index, then the term)."""
        rows = [(int(s.kind), *s.origin, *s.axis, *s.tip[:3, :3].flatten(), *s.tip[:3, 3]) for s in self.segments]
        terms = [(k, *t) for k, s in enumerate(self.segments) for t in s.inertia]
        return np.array(rows, dtype=float), np.array(terms, dtype=float).reshape(-1, 11)


def origin_matrix(origin):
    from modbot_description.library import pose
    if origin is None:
        return np.eye(4)
    return pose(origin.xyz or (0.0, 0.0, 0.0), origin.rpy or (0.0, 0.0, 0.0))


def to_frame(T):
    R = T[:3, :3]
    return PyKDL.Frame(PyKDL.Rotation(*R.flatten().tolist()), PyKDL.Vector(*T[:3, 3].tolist()))


def _inertia(inertial, T_link_body):
    """The inertia term (SegmentSpec.inertia) of a URDF <inertial>, expressed in a frame where the
    body's link frame is T; None for a massless link."""
    if inertial is None or not inertial.mass:
        return None
    T = T_link_body @ origin_matrix(inertial.origin)
    i = inertial.inertia
    I = np.array([[i.ixx, i.ixy, i.ixz], [i.ixy, i.iyy, i.iyz], [i.ixz, i.iyz, i.izz]])
    Ic = T[:3, :3] @ I @ T[:3, :3].T
    return tuple(float(x) for x in (inertial.mass, *T[:3, 3], *Ic[[0, 1, 2, 0, 0, 1], [0, 1, 2, 1, 2, 2]]))


def default_tip(robot):
    """The only leaf of a serial URDF; else ``tool0`` if present."""
    parents = {j.parent for j in robot.joints}
    leaves = sorted(l.name for l in robot.links if l.name not in parents)
    if len(leaves) == 1:
        return leaves[0]
    if "tool0" in robot.link_map:
        return "tool0"
    raise ModelError(f"URDF '{robot.name}' branches (leaves: {', '.join(leaves)}): give tip_link")


def build_chain(robot, base_link=None, tip_link=None):
    """KdlChain of the URDF (an urdf_parser_py Robot) from base_link (default: root) to tip_link."""
    base_link = base_link or robot.get_root()
    tip_link = tip_link or default_tip(robot)
    for name in (base_link, tip_link):
        if name not in robot.link_map:
            raise ModelError(f"URDF '{robot.name}' has no link '{name}' (links: {', '.join(sorted(robot.link_map))})")
    try:
        path = robot.get_chain(base_link, tip_link, joints=True, links=False, fixed=True)
    except KeyError:
        path = []
    joints_on_path = [robot.joint_map[n] for n in path]
    if not joints_on_path or joints_on_path[0].parent != base_link:
        raise ModelError(f"URDF '{robot.name}': no kinematic chain from '{base_link}' down to '{tip_link}'")

    child_joints = {}
    for j in robot.joints:
        child_joints.setdefault(j.parent, []).append(j)
    on_path = {j.name for j in joints_on_path}

    segments, infos, offsets = [], [], {base_link: (-1, np.eye(4))}
    segment, T_seg = -1, np.eye(4)           # current segment, current link's pose in it
    pending = np.eye(4)                      # fixed transforms since the last segment's tip
    inertia_of = {}

    def fold(link_name, T_in_segment, seg):
        """Add link_name and its off-path rigid subtree to segment seg's inertia terms."""
        link = robot.link_map[link_name]
        term = _inertia(link.inertial, T_in_segment)
        if term is not None:
            inertia_of.setdefault(seg, []).append(term)
        for j in child_joints.get(link_name, []):
            if j.name not in on_path:
                fold(j.child, T_in_segment @ origin_matrix(j.origin), seg)

    for j in joints_on_path:
        T_origin = origin_matrix(j.origin)
        if j.type in ACTUATED:
            F = pending @ T_origin
            axis = np.array(j.axis if j.axis is not None else (1.0, 0.0, 0.0), dtype=float)
            axis /= np.linalg.norm(axis)
            kind = PyKDL.Joint.TransAxis if j.type == "prismatic" else PyKDL.Joint.RotAxis
            segments.append(SegmentSpec(j.child, j.name, kind, tuple(F[:3, 3].tolist()),
                                        tuple((F[:3, :3] @ axis).tolist()), F))
            segment += 1
            limit = j.limit
            continuous = j.type == "continuous" or limit is None or limit.lower is None or limit.upper is None \
                or limit.lower >= limit.upper
            infos.append(JointInfo(j.name, j.type, -math.inf if continuous else float(limit.lower),
                                   math.inf if continuous else float(limit.upper),
                                   float(limit.velocity) if limit is not None and limit.velocity else math.inf,
                                   float(limit.effort) if limit is not None and limit.effort else math.inf))
            pending, T_seg = np.eye(4), np.eye(4)
            offsets[j.child] = (segment, np.eye(4))
            fold(j.child, np.eye(4), segment)
        else:
            pending = pending @ T_origin
            T_seg = T_seg @ T_origin
            offsets[j.child] = (segment, T_seg.copy())
            if segment >= 0:
                fold(j.child, T_seg, segment)
    if not infos:
        raise ModelError(f"URDF '{robot.name}': no actuated joint between '{base_link}' and '{tip_link}'")
    # Side branches hanging off the base carry no dynamics (the base is fixed); links beyond the tip
    # were folded into the last segment with their parents.
    segments = [replace(s, inertia=tuple(inertia_of.get(k, ()))) for k, s in enumerate(segments)]
    fixed = tip_link + "_fixed"
    segments.append(SegmentSpec(fixed, fixed, PyKDL.Joint.Fixed, (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), pending))
    return KdlChain(segments, infos, offsets, base_link, tip_link)
