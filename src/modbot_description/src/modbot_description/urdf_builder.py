"""RobotConfig → URDF (thesis §4.4.1), deterministic to the byte.

Frames (the kinematic rule, see docs/modules.md): each active module k is two links joined by a
fixed joint that carries the coupling twist α_k. ``module{k}_housing`` is the child of the
revolute ``joint{k}`` (z = joint axis, x = along the module); ``module{k}_coupling`` sits where the
next module's joint frame goes: ``Trans(a, 0, 0) · RotX(α_k) · Trans(0, 0, −d)`` from the housing,
with a = link_length, d = axis_offset. ``tool0`` (Table 3.1's frame n+1) is d along the last
coupling's z, at the last module's output face; a gripper mounts there with its approach axis along
``tool0``'s x, and adds ``tcp`` where its fingertips meet.
"""
import math
import xml.etree.ElementTree as ET

import numpy as np

from modbot_description.config import joint_name
from modbot_description.dh import dh_table
from modbot_description.fourbar import FINGER_JOINTS, SIDES, GripperKinematics
from modbot_description.library import Limits, load_library, matrix_rpy, pose

HARDWARE_INTERFACES = ("PositionJointInterface", "VelocityJointInterface", "EffortJointInterface")
PASSIVE_VELOCITY = 10.0   # rad/s: finger joints follow the servo (0.1 s / 60° class), never commanded
COLORS = {"base": "0.55 0.42 0.30 1", "housing": "0.15 0.15 0.17 1", "coupling": "0.85 0.85 0.85 1",
          "gripper": "0.20 0.35 0.75 1", "finger": "0.90 0.55 0.10 1"}


def _num(x):
    """Shortest text that reads back as the same double (so a parsed URDF is exact)."""
    return repr(0.0 if abs(x) < 1e-15 else float(x))


def _vec(v):
    return " ".join(_num(x) for x in v)


def housing_to_coupling(active, twist_rad):
    """Pose of ``module{k}_coupling`` in ``module{k}_housing`` (the twist joint's origin)."""
    a, d = active.link_length, active.axis_offset
    return pose((a, d * math.sin(twist_rad), -d * math.cos(twist_rad)), (twist_rad, 0.0, 0.0))


class _Urdf:
    """Small helper that writes URDF elements in a fixed order."""

    def __init__(self, name):
        self.robot = ET.Element("robot", name=name)
        for n, rgba in COLORS.items():
            ET.SubElement(ET.SubElement(self.robot, "material", name=n), "color", rgba=rgba)

    @staticmethod
    def _origin(parent, T):
        ET.SubElement(parent, "origin", xyz=_vec(T[:3, 3]), rpy=_vec(matrix_rpy(T[:3, :3])))

    def link(self, name, inertial=None, shapes=(), material=None):
        link = ET.SubElement(self.robot, "link", name=name)
        if inertial is not None:
            el = ET.SubElement(link, "inertial")
            ET.SubElement(el, "origin", xyz=_vec(inertial.com), rpy="0 0 0")
            ET.SubElement(el, "mass", value=_num(inertial.mass))
            (ixx, ixy, ixz), (_, iyy, iyz), (_, _, izz) = inertial.inertia
            ET.SubElement(el, "inertia", ixx=_num(ixx), ixy=_num(ixy), ixz=_num(ixz),
                          iyy=_num(iyy), iyz=_num(iyz), izz=_num(izz))
        for tag in ("visual", "collision"):
            for T, geometry in shapes:
                el = ET.SubElement(link, tag)
                self._origin(el, T)
                kind, attrs = geometry
                ET.SubElement(ET.SubElement(el, "geometry"), kind, **attrs)
                if tag == "visual" and material:
                    ET.SubElement(el, "material", name=material)
        return link

    def joint(self, name, jtype, parent, child, T, axis=None, limits=None, dynamics=None):
        joint = ET.SubElement(self.robot, "joint", name=name, type=jtype)
        self._origin(joint, T)
        ET.SubElement(joint, "parent", link=parent)
        ET.SubElement(joint, "child", link=child)
        if axis is not None:
            ET.SubElement(joint, "axis", xyz=_vec(axis))
        if limits is not None:
            ET.SubElement(joint, "limit", lower=_num(limits.lower), upper=_num(limits.upper),
                          effort=_num(limits.effort), velocity=_num(limits.velocity))
        if dynamics is not None:
            ET.SubElement(joint, "dynamics", damping=_num(dynamics[0]), friction=_num(dynamics[1]))

    def transmission(self, joint):
        t = ET.SubElement(self.robot, "transmission", name=f"{joint}_transmission")
        ET.SubElement(t, "type").text = "transmission_interface/SimpleTransmission"
        j = ET.SubElement(t, "joint", name=joint)
        for hw in HARDWARE_INTERFACES:
            ET.SubElement(j, "hardwareInterface").text = f"hardware_interface/{hw}"
        a = ET.SubElement(t, "actuator", name=f"{joint}_motor")
        ET.SubElement(a, "mechanicalReduction").text = "1"

    def xml(self):
        ET.indent(self.robot, space="  ")
        return '<?xml version="1.0"?>\n' + ET.tostring(self.robot, encoding="unicode") + "\n"


def _box(size, center, T=None):
    T0 = pose(center) if T is None else T @ pose(center)
    return T0, ("box", {"size": _vec(size)})


def _cylinder_x(radius, x0, x1, T):
    """A cylinder along the x axis of frame T from x0 to x1 (URDF cylinders lie along z)."""
    return T @ pose((0.5 * (x0 + x1), 0.0, 0.0), (0.0, math.pi / 2, 0.0)), (
        "cylinder", {"radius": _num(radius), "length": _num(abs(x1 - x0))})


def _volume(shape):
    kind, attrs = shape[1]
    if kind == "box":
        return float(np.prod([float(s) for s in attrs["size"].split()]))
    return math.pi * float(attrs["radius"]) ** 2 * float(attrs["length"])


def _spacers(config, library):
    """Spacers along the joint axes (and tool0's z) that make the DH d's equal the overrides.

    A spacer δ_k on joint k moves everything from joint k on along z_k, which changes d_k by δ_k
    and no other DH parameter, so one correction from the nominal build is exact.
    """
    if not config.structural_overrides:
        return {}
    nominal = dh_table(_build(config, library, {}), "base_link", "tool0")
    return {k: target - nominal.rows[int(k[1:]) - 1].d for k, target in config.structural_overrides.items()}


def build_urdf(config, library=None):
    """URDF XML (a string) of a validated RobotConfig."""
    library = library or load_library()
    spacers = _spacers(config, library)
    return _build(config, library, spacers)


def _build(config, library, spacers):
    act, base, grip = library.active, library.base, library.gripper
    u = _Urdf(config.name)
    u.link("base_link", base.inertial,
           [_box(base.plate_box["size"], base.plate_box["center"]),
            _box(base.column_box["size"], base.column_box["center"])], "base")
    parent, T_parent = "base_link", pose(*base.mounts[config.mount])
    housing_shape = _box(act.housing_box["size"], act.housing_box["center"])
    for k, spec in enumerate(config.active, start=1):
        twist = math.radians(spec.twist_deg)
        T_hc = housing_to_coupling(act, twist)
        coupling_shape = _cylinder_x(act.coupling_cylinder["radius"], act.coupling_cylinder["from_x"],
                                     act.link_length, np.linalg.inv(T_hc))
        share = _volume(housing_shape) / (_volume(housing_shape) + _volume(coupling_shape))
        housing, coupling = f"{spec.name}_housing", f"{spec.name}_coupling"
        u.joint(joint_name(k), "revolute", parent, housing, T_parent @ pose((0, 0, spacers.get(f"d{k}", 0.0))),
                axis=(0, 0, 1), limits=config.joint_limits[joint_name(k)], dynamics=(act.damping, act.friction))
        u.link(housing, act.inertial.scaled(share), [housing_shape], "housing")
        u.joint(f"{spec.name}_twist", "fixed", housing, coupling, T_hc)
        u.link(coupling, act.inertial.scaled(1.0 - share).expressed_in(T_hc), [coupling_shape], "coupling")
        parent, T_parent = coupling, np.eye(4)
    n = config.dof
    u.joint("tool0_joint", "fixed", parent, "tool0", pose((0, 0, act.axis_offset + spacers.get(f"d{n + 1}", 0.0))))
    u.link("tool0")
    if config.gripper:
        _gripper(u, grip)
    for k in range(1, n + 1):
        u.transmission(joint_name(k))
    return u.xml()


def _gripper(u, grip):
    """gripper_base_link on tool0 (approach axis = tool0's x), two four-bar fingers and tcp."""
    kin = GripperKinematics(grip.fourbar)
    body = _box(grip.body_box["size"], grip.body_box["center"])
    reference = {side: kin.finger_points(kin.servo_open, side) for side in SIDES}
    links = {"l2": ("A", "B"), "l3": ("B", "C"), "l4": ("D", "C")}
    shapes = {side: {name: _bar(reference[side][p], reference[side][q], kin.finger_width)
                     for name, (p, q) in links.items()} for side in SIDES}
    finger_volume = sum(_volume(s) for side in SIDES for s in shapes[side].values())
    total = _volume(body) + finger_volume
    u.joint("gripper_mount", "fixed", "tool0", "gripper_base_link", pose(rpy=(0.0, math.pi / 2, 0.0)))
    u.link("gripper_base_link", grip.inertial.scaled(_volume(body) / total), [body], "gripper")
    ranges = kin.joint_ranges()
    for side in SIDES:
        axis = (0, -1, 0) if side == "left" else (0, 1, 0)
        names = FINGER_JOINTS[side]
        for name, (p, q) in links.items():
            parent = f"{side}_l2" if name == "l3" else "gripper_base_link"
            origin = reference[side][p] - (reference[side]["A"] if name == "l3" else 0.0)
            lo, hi = ranges[names[name]]
            child = f"{side}_{name}"
            u.joint(names[name], "revolute", parent, child, pose(origin), axis=axis,
                    limits=Limits(lo - 1e-6, hi + 1e-6, PASSIVE_VELOCITY, grip.servo["stall_torque"]))
            T_link = pose(reference[side][p])           # the child's frame in gripper_base_link
            bar = shapes[side][name]
            u.link(child, grip.inertial.scaled(_volume(bar) / total).expressed_in(T_link),
                   [(np.linalg.inv(T_link) @ bar[0], bar[1])], "finger")
    closed = kin.fingertips(kin.servo_closed)[0]
    u.joint("tcp_joint", "fixed", "gripper_base_link", "tcp", pose((0.0, 0.0, closed[2])))
    u.link("tcp")


def _bar(p, q, width):
    """A box of the given width from point p to q (gripper frame), lying in the x-z plane."""
    v = q - p
    length = float(np.linalg.norm(v))
    pitch = math.atan2(v[0], v[2])          # rotate the box's z onto v within the x-z plane
    return pose(0.5 * (p + q), (0.0, pitch, 0.0)), ("box", {"size": _vec((width, width, length))})
