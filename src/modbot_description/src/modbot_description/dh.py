"""Modified (Craig) DH parameters read back from any serial URDF (thesis eq. 2.1, Table 3.1).

Frame i lies on joint i's axis z_i; x_i is the common normal from z_i to z_{i+1}, so that
``T(i-1 → i) = RotX(α_{i-1}) · Dx(a_{i-1}) · RotZ(θ_i) · Dz(d_i)``. Where DH is not unique:

* parallel consecutive axes: x_i passes through the URDF origin of the joint that follows joint i
  (for a modbot arm, the coupling's frame, i.e. where the next module's joint frame sits);
* intersecting axes: x_i = ±(z_i × z_{i+1}), the sign that agrees with that joint's x axis;
* frame 0 is ``base_link`` when joint 1's axis is its z axis; otherwise frame 0 keeps base_link's
  z axis and ``base_offset`` = (θ0, d0) says where it is: base_link · RotZ(θ0) · Dz(d0);
* the last row describes the tip link (``tool0``): its θ is a constant.

Angles are in (−π, π]. ``DHTable.transform(q)`` recomposes the chain, and ``dh_table`` checks it
against the URDF's own forward kinematics, so a table is never silently wrong.
"""
import math
from dataclasses import dataclass
from typing import List, Optional, Tuple

import numpy as np
from urdf_parser_py.urdf import URDF

from modbot_description.errors import ConfigError
from modbot_description.library import pose

EPS = 1e-9
ACTUATED = ("revolute", "continuous", "prismatic")


@dataclass(frozen=True)
class DHRow:
    i: int
    alpha: float           # α_{i-1} (rad)
    a: float               # a_{i-1} (m)
    d: float               # d_i (m); for a prismatic joint its value at q = 0
    theta: float           # θ_i at q = 0 (rad): the joint offset; the constant θ of the tip row
    joint: Optional[str]   # joint i, None for the tip row
    joint_type: str        # revolute / prismatic / fixed (tip row)


@dataclass(frozen=True)
class DHTable:
    base_link: str
    tip_link: str
    rows: List[DHRow]
    base_offset: Tuple[float, float] = (0.0, 0.0)    # (θ0 rad, d0 m) of frame 0 in base_link

    def transform(self, q):
        """4x4 pose of the tip in base_link for joint values q (rad, m), by eq. 2.2."""
        q = list(q)
        T = _rz(self.base_offset[0]) @ _dz(self.base_offset[1])
        for row in self.rows:
            theta, d = row.theta, row.d
            if row.joint_type in ("revolute", "continuous"):
                theta += q[row.i - 1]
            elif row.joint_type == "prismatic":
                d += q[row.i - 1]
            T = T @ _rx(row.alpha) @ _dx(row.a) @ _rz(theta) @ _dz(d)
        return T

    def as_dict(self):
        return {"base_link": self.base_link, "tip_link": self.tip_link,
                "base_offset": {"theta0": self.base_offset[0], "d0": self.base_offset[1]},
                "rows": [{"i": r.i, "alpha": r.alpha, "a": r.a, "d": r.d, "theta_offset": r.theta,
                          "joint": r.joint, "type": r.joint_type} for r in self.rows]}

    def format(self):
        """The table as text, angles in degrees (as in the thesis' Table 3.1)."""
        lines = [f"modified DH, {self.base_link} -> {self.tip_link}",
                 f"{'i':>2}  {'alpha_(i-1) [deg]':>17}  {'a_(i-1) [m]':>11}  {'d_i [m]':>9}  {'theta_i':>18}  joint"]
        for r in self.rows:
            offset = math.degrees(r.theta)
            if r.joint_type in ("revolute", "continuous"):
                theta = f"q{r.i}" + (f" {offset:+.4g} deg" if abs(offset) > 1e-9 else "")
            elif r.joint_type == "prismatic":
                theta = f"{offset:.4g} deg (d + q{r.i})"
            else:
                theta = f"{offset:.4g} deg"
            lines.append(f"{r.i:>2}  {_deg(r.alpha):>17}  {r.a:>11.6g}  {r.d:>9.6g}  {theta:>18}  {r.joint or self.tip_link}")
        if any(abs(x) > EPS for x in self.base_offset):
            lines.append(f"frame 0 = {self.base_link} * RotZ({math.degrees(self.base_offset[0]):.4g} deg) "
                         f"* Dz({self.base_offset[1]:.6g} m)")
        return "\n".join(lines)


def _deg(x):
    return f"{math.degrees(x):.6g}"


def _rx(a):
    return pose(rpy=(a, 0.0, 0.0))


def _rz(t):
    return pose(rpy=(0.0, 0.0, t))


def _dx(a):
    return pose((a, 0.0, 0.0))


def _dz(d):
    return pose((0.0, 0.0, d))


def _clean(x):
    return 0.0 if abs(x) < 1e-12 else float(x)


def _angle(u, v, axis):
    """Signed angle from u to v about axis, in (−π, π]."""
    a = math.atan2(np.dot(np.cross(u, v), axis), np.dot(u, v))
    return math.pi if a <= -math.pi + 1e-12 else _clean(a)


def _common_normal(p1, u1, p2, u2, hint_point, hint_x):
    """Feet f (on line 1) and g (on line 2), length a ≥ 0 and direction x of the DH common normal."""
    n = np.cross(u1, u2)
    s = np.linalg.norm(n)
    w = p2 - p1
    if s > EPS:                                  # skew or intersecting
        f = p1 + np.dot(np.cross(w, u2), n) / s ** 2 * u1
        g = p2 + np.dot(np.cross(w, u1), n) / s ** 2 * u2
        a = np.linalg.norm(g - f)
        if a > EPS:
            return f, g, a, (g - f) / a
        x = n / s
        return f, g, 0.0, (x if np.dot(x, hint_x) >= 0 else -x)
    f = p1 + np.dot(hint_point - p1, u1) * u1    # parallel: x through the hint point
    r = w - np.dot(w, u1) * u1
    a = np.linalg.norm(r)
    if a > EPS:
        return f, f + r, a, r / a
    x = hint_x - np.dot(hint_x, u1) * u1          # collinear: keep the hint's x direction
    if np.linalg.norm(x) < EPS:
        x = np.cross(u1, [1.0, 0.0, 0.0]) if abs(u1[0]) < 0.9 else np.cross(u1, [0.0, 1.0, 0.0])
    return f, f, 0.0, x / np.linalg.norm(x)


def _chain(robot, base_link, tip_link):
    try:
        names = robot.get_chain(base_link, tip_link, joints=True, links=False, fixed=True)
    except KeyError as e:
        raise ConfigError(f"URDF has no link {e} (links: {', '.join(sorted(robot.link_map))})") from None
    if not names:
        raise ConfigError(f"URDF: no kinematic chain from {base_link} to {tip_link}")
    return [robot.joint_map[n] for n in names]


def _joint_origin(joint):
    o = joint.origin
    return pose(o.xyz if o is not None and o.xyz else (0, 0, 0), o.rpy if o is not None and o.rpy else (0, 0, 0))


def urdf_fk(chain, q):
    """Tip pose of a URDF joint chain at joint values q (a numpy reference for DH checks)."""
    T, k = np.eye(4), 0
    for j in chain:
        T = T @ _joint_origin(j)
        if j.type in ACTUATED:
            axis = np.array(j.axis if j.axis is not None else (1.0, 0.0, 0.0), dtype=float)
            axis /= np.linalg.norm(axis)
            M = np.eye(4)
            if j.type == "prismatic":
                M[:3, 3] = axis * q[k]
            else:
                K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
                M[:3, :3] = np.eye(3) + math.sin(q[k]) * K + (1 - math.cos(q[k])) * K @ K
            T, k = T @ M, k + 1
    return T


def dh_table(urdf_xml, base_link="base_link", tip_link="tool0"):
    """The modified DH table of the serial chain base_link → tip_link of a URDF (string)."""
    try:
        robot = URDF.from_xml_string(urdf_xml)
    except Exception as e:      # urdf_parser_py raises bare Exceptions for malformed XML
        raise ConfigError(f"URDF cannot be parsed: {e}") from None
    chain = _chain(robot, base_link, tip_link)
    # World (base_link) lines of the actuated joints at q = 0, and the point/x hint after each.
    lines, hints, T = [], [], np.eye(4)
    for j in chain:
        T = T @ _joint_origin(j)
        if hints and hints[-1] is None:
            hints[-1] = (T[:3, 3].copy(), T[:3, 0].copy())
        if j.type in ACTUATED:
            axis = np.array(j.axis if j.axis is not None else (1.0, 0.0, 0.0), dtype=float)
            lines.append((T[:3, 3].copy(), T[:3, :3] @ (axis / np.linalg.norm(axis)), j))
            hints.append(None)
    if not lines:
        raise ConfigError(f"URDF: no actuated joint between {base_link} and {tip_link}")
    if hints[-1] is None:
        hints[-1] = (T[:3, 3].copy(), T[:3, 0].copy())
    tip_origin, tip_z, tip_x = T[:3, 3], T[:3, 2], T[:3, 0]

    # Frame 0: base_link's z axis, x through base_link's origin where DH leaves the choice.
    o, z0 = np.zeros(3), np.array([0.0, 0.0, 1.0])
    f0, g, a, x = _common_normal(o, z0, lines[0][0], lines[0][1], o, np.array([1.0, 0.0, 0.0]))
    base_offset = (_angle(np.array([1.0, 0.0, 0.0]), x, z0), _clean(np.dot(f0, z0)))
    frames = [(f0, z0, x, a, g)]   # per frame: origin, z, x, a to next, foot on next
    for i, (p, z, joint) in enumerate(lines):
        nxt = lines[i + 1][:2] if i + 1 < len(lines) else (tip_origin, tip_z)
        f, g_next, a, x = _common_normal(p, z, nxt[0], nxt[1], *hints[i])
        frames.append((f, z, x, a, g_next))
    rows = []
    for i in range(1, len(frames) + 1):
        _, z_prev, x_prev, a_prev, foot = frames[i - 1]
        if i < len(frames):
            origin, z, x = frames[i][0], frames[i][1], frames[i][2]
            joint = lines[i - 1][2]
            name, jtype = joint.name, ("prismatic" if joint.type == "prismatic" else "revolute")
        else:
            origin, z, x, name, jtype = tip_origin, tip_z, tip_x, None, "fixed"
        rows.append(DHRow(i, _angle(z_prev, z, x_prev), _clean(a_prev), _clean(np.dot(origin - foot, z)),
                          _angle(x_prev, x, z), name, jtype))
    table = DHTable(base_link, tip_link, rows, base_offset)
    _check(table, chain, len(lines))
    return table


def _check(table, chain, n):
    rng = np.random.default_rng(0)
    for q in [np.zeros(n)] + [rng.uniform(-math.pi, math.pi, n) for _ in range(5)]:
        err = np.abs(table.transform(q) - urdf_fk(chain, q)).max()
        if err > 1e-9:
            raise ConfigError(f"URDF {table.base_link} -> {table.tip_link}: the tip frame is not a DH frame "
                              f"of the chain (recomposed pose off by {err:.3g}); no DH table exists for it")
