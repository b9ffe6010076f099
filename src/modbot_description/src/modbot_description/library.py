"""The module library: the active, base and gripper modules of thesis §2.1 as typed data.

The numbers live in ``config/modules.yaml`` (tables 3.3-3.8, 6.1, 6.2, §2.3.1); this module reads
them once, checks them, and offers them with the few operations the URDF builder needs.
"""
import math
import os
from dataclasses import dataclass
from typing import Dict, Tuple

import numpy as np
import yaml

from modbot_description.errors import ConfigError

PACKAGE_DIR = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
LIBRARY_PATH = os.path.join(PACKAGE_DIR, "config", "modules.yaml")

Vec3 = Tuple[float, float, float]


@dataclass(frozen=True)
class Inertial:
    """Mass (kg), centre of mass (m) and inertia about the centre of mass (kg·m²) in one frame."""

    mass: float
    com: Vec3
    inertia: Tuple[Vec3, Vec3, Vec3]

    @classmethod
    def from_dict(cls, d, where):
        i = d["inertia"]
        m = ((i["ixx"], i["ixy"], i["ixz"]), (i["ixy"], i["iyy"], i["iyz"]), (i["ixz"], i["iyz"], i["izz"]))
        inertial = cls(float(d["mass"]), tuple(float(c) for c in d["com"]), tuple(tuple(float(v) for v in r) for r in m))
        if inertial.mass <= 0 or np.any(np.linalg.eigvalsh(np.array(inertial.inertia)) <= 0):
            raise ConfigError(f"{where}: mass must be positive and the inertia positive definite")
        return inertial

    def scaled(self, factor):
        """The same body with its mass and inertia scaled (a share of it at the same centre of mass)."""
        return Inertial(self.mass * factor, self.com, tuple(tuple(v * factor for v in r) for r in self.inertia))

    def expressed_in(self, pose):
        """The same body expressed in a frame whose 4x4 pose in the current frame is ``pose``."""
        R, p = pose[:3, :3], pose[:3, 3]
        com = R.T @ (np.array(self.com) - p)
        inertia = R.T @ np.array(self.inertia) @ R
        return Inertial(self.mass, tuple(com), tuple(tuple(r) for r in inertia))


@dataclass(frozen=True)
class Limits:
    """URDF joint limits: position (rad), velocity (rad/s), effort (N·m)."""

    lower: float
    upper: float
    velocity: float
    effort: float


@dataclass(frozen=True)
class ActiveModule:
    link_length: float      # a (m): joint axis to the next joint axis, along the module's x
    axis_offset: float      # d (m): joint origin to the module interface, along the joint axis
    twist_step_deg: int
    limits: Limits
    damping: float
    friction: float
    inertial: Inertial
    housing_box: dict
    coupling_cylinder: dict
    actuator: dict


@dataclass(frozen=True)
class BaseModule:
    inertial: Inertial
    plate_box: dict
    column_box: dict
    mounts: Dict[str, Tuple[Vec3, Vec3]]   # name -> (xyz, rpy) of joint 1 in base_link


@dataclass(frozen=True)
class GripperModule:
    inertial: Inertial
    body_box: dict
    servo: dict
    fourbar: dict


@dataclass(frozen=True)
class ModuleLibrary:
    active: ActiveModule
    base: BaseModule
    gripper: GripperModule
    path: str


def _section(data, key, path):
    if not isinstance(data.get(key), dict):
        raise ConfigError(f"{path}: '{key}' must be a mapping")
    return data[key]


def load_library(path=LIBRARY_PATH):
    """Read and check the module library YAML (default: the shipped ``config/modules.yaml``)."""
    try:
        with open(path) as f:
            data = yaml.safe_load(f)
    except (OSError, yaml.YAMLError) as e:
        raise ConfigError(f"{path}: cannot read the module library: {e}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: the module library must be a mapping")
    try:
        a, b, g = (_section(data, k, path) for k in ("active", "base", "gripper"))
        lim = a["limits"]
        active = ActiveModule(
            link_length=float(a["link_length"]), axis_offset=float(a["axis_offset"]),
            twist_step_deg=int(a["twist_step_deg"]),
            limits=Limits(float(lim["lower"]), float(lim["upper"]), float(lim["velocity"]), float(lim["effort"])),
            damping=float(a["dynamics"]["damping"]), friction=float(a["dynamics"]["friction"]),
            inertial=Inertial.from_dict(a["inertial"], f"{path}: active.inertial"),
            housing_box=a["housing_box"], coupling_cylinder=a["coupling_cylinder"], actuator=a["actuator"])
        base = BaseModule(
            inertial=Inertial.from_dict(b["inertial"], f"{path}: base.inertial"),
            plate_box=b["plate_box"], column_box=b["column_box"],
            mounts={name: (tuple(m["xyz"]), tuple(m["rpy"])) for name, m in b["mounts"].items()})
        gripper = GripperModule(
            inertial=Inertial.from_dict(g["inertial"], f"{path}: gripper.inertial"),
            body_box=g["body_box"], servo=g["servo"], fourbar=g["fourbar"])
    except (KeyError, TypeError, ValueError) as e:
        raise ConfigError(f"{path}: malformed module library ({type(e).__name__}: {e})") from None
    return ModuleLibrary(active, base, gripper, path)


def rpy_matrix(rpy):
    """Rotation matrix of URDF roll-pitch-yaw (fixed axes X, then Y, then Z)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def pose(xyz=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0)):
    """4x4 homogeneous transform of a URDF ``<origin xyz rpy>``."""
    T = np.eye(4)
    T[:3, :3] = rpy_matrix(rpy)
    T[:3, 3] = xyz
    return T


def matrix_rpy(R):
    """URDF roll-pitch-yaw of a rotation matrix (the inverse of ``rpy_matrix``)."""
    pitch = math.atan2(-R[2, 0], math.hypot(R[0, 0], R[1, 0]))
    if abs(math.cos(pitch)) < 1e-12:      # gimbal lock: put all of the rotation into yaw
        return (0.0, pitch, math.atan2(-R[0, 1], R[1, 1]))
    return (math.atan2(R[2, 1], R[2, 2]), pitch, math.atan2(R[1, 0], R[0, 0]))
