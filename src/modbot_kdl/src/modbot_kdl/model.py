"""RobotModel: kinematics and dynamics of a serial arm on Orocos KDL (thesis chapter 3).

Built from a URDF (any serial one, or a modbot configuration) by ``kdl_chain.build_chain``. All
quantities are SI and in ``base_link``; joint vectors are checked (length, NaN/inf) and a bad one
raises ``ModelError`` (a ``ValueError``) naming the joint.

The solvers run in ``modbot_kdl._kdl``, a compiled module over the same orocos_kdl library and the
same chain (``kdl_chain.SegmentSpec`` builds both): one call takes the joint vectors as float64
arrays (or lists), checks length and finiteness in C and returns a new numpy array, where PyKDL's
bindings move one number per call (issue 18). Any other input is converted and checked here and
the call retried, so lists, ints, float32 and strided arrays give the same numbers. ``chain`` is
the PyKDL chain, for the IK solvers.

>>> m = RobotModel.from_config("thesis_3dof")
>>> [round(x, 6) + 0.0 for x in m.fk([0, 0, 0])[:3, 3]]  # tool0 at q = 0 (Table 3.1, eq. 3.6-3.8)
[0.336, 0.0, 0.427]
"""
import dataclasses
import math
import weakref

import numpy as np
import PyKDL
from urdf_parser_py.urdf import URDF

from modbot_kdl._kdl import Model as _CompiledModel
from modbot_kdl.errors import ModelError
from modbot_kdl.kdl_chain import build_chain

GRAVITY = (0.0, 0.0, -9.81)


class RobotModel:
    """A serial chain base_link → tip_link with its joint limits, on KDL solvers."""

    def __init__(self, kdl, urdf=None, gravity=GRAVITY):
        self._kdl = kdl
        self.urdf = urdf
        self.gravity_vector = tuple(gravity)
        self.chain = kdl.chain
        self.base_link, self.tip_link = kdl.base_link, kdl.tip_link
        self.joint_names = [j.name for j in kdl.joints]
        self.joint_types = [j.type for j in kdl.joints]
        self.n = len(self.joint_names)
        self.lower = np.array([j.lower for j in kdl.joints])
        self.upper = np.array([j.upper for j in kdl.joints])
        self.velocity_limits = np.array([j.velocity for j in kdl.joints])
        self.effort_limits = np.array([j.effort for j in kdl.joints])
        self.link_names = list(kdl.link_offsets)
        self._c = _CompiledModel(*kdl.tables(), self.gravity_vector)

    # construction
    @classmethod
    def from_urdf(cls, xml, base_link=None, tip_link=None, gravity=GRAVITY):
        """Model of the chain base_link → tip_link (defaults: the root; the only leaf, else tool0)."""
        try:
            robot = URDF.from_xml_string(xml)
        except Exception as e:          # urdf_parser_py raises bare Exceptions
            raise ModelError(f"URDF cannot be parsed: {e}") from None
        return cls(build_chain(robot, base_link, tip_link), xml, gravity)

    @classmethod
    def from_config(cls, name_or_path, tip_link="tool0", gravity=GRAVITY):
        """Model of a modbot configuration (shipped name or YAML path), base_link → tip_link."""
        from modbot_description import build_urdf, load_config
        return cls.from_urdf(build_urdf(load_config(name_or_path)), "base_link", tip_link, gravity)

    def with_payload(self, mass, com=(0.0, 0.0, 0.0)):
        """A copy with a point mass (kg) at the tip link, ``com`` (m) in the tip frame (thesis §3.5)."""
        if not (math.isfinite(mass) and mass >= 0):
            raise ModelError(f"payload mass must be a finite number ≥ 0 kg, got {mass}")
        segments = list(self._kdl.segments)
        tip_in_last = self.chain.getSegment(len(segments) - 1).getFrameToTip()
        point = tip_in_last * PyKDL.Vector(*com)
        last = segments[-2]          # the last moving segment carries the fixed tip segment
        point_mass = (mass, point.x(), point.y(), point.z()) + (0.0,) * 6      # no rotational inertia
        segments[-2] = dataclasses.replace(last, inertia=last.inertia + (point_mass,))
        kdl = dataclasses.replace(self._kdl, segments=segments)
        return RobotModel(kdl, self.urdf, self.gravity_vector)

    # argument checking and conversion
    def check(self, q, what="q"):
        """q as a float array, or ModelError naming the offending joint."""
        try:
            v = np.array([float(x) for x in q])
        except (TypeError, ValueError):
            raise ModelError(f"{what} must be a sequence of {self.n} numbers, got {q!r}") from None
        if len(v) != self.n:
            raise ModelError(f"{what} has {len(v)} values; {self.n} needed for {', '.join(self.joint_names)}")
        bad = np.flatnonzero(~np.isfinite(v))
        if bad.size:
            i = bad[0]
            raise ModelError(f"{what}[{i}] ({self.joint_names[i]}) is {v[i]}: must be finite")
        return v

    def _checked(self, *vectors):
        """The joint vectors q, qd, qdd checked and converted here: the path of any input the
        compiled call refused, so that its ModelError names the joint."""
        return [self.check(v, what) for v, what in zip(vectors, ("q", "qd", "qdd"))]

    def within_limits(self, q, tol=1e-9):
        q = self.check(q)
        return bool(np.all(q >= self.lower - tol) and np.all(q <= self.upper + tol))

    # kinematics
    def fk(self, q, all_links=False):
        """Tip pose (4x4) in base_link; with ``all_links`` a dict link → pose for every chain link."""
        if not all_links:
            try:
                return self._c.fk(q)
            except (TypeError, ValueError):
                return self._c.fk(*self._checked(q))
        segment_poses = {-1: np.eye(4), **dict(enumerate(self._c.segment_poses(*self._checked(q))))}
        return {link: segment_poses[seg] @ off for link, (seg, off) in self._kdl.link_offsets.items()}

    def jacobian(self, q):
        """6 x n geometric Jacobian (eq. 3.9): rows vx vy vz wx wy wz in base_link, point at the tip."""
        try:
            return self._c.jacobian(q)
        except (TypeError, ValueError):
            return self._c.jacobian(*self._checked(q))

    def task_jacobian(self, q):
        """The Jacobian rows that singularity is judged on: position rows if n < 6, else all."""
        J = self.jacobian(q)
        return J[:3] if self.n < 6 else J

    def singular_values(self, q):
        """Singular values of the task Jacobian, largest first (eq. 3.11)."""
        return np.linalg.svd(self.task_jacobian(q), compute_uv=False)

    def det(self, q):
        """∏σᵢ of the task Jacobian: eq. 3.12 without its sign ambiguity (≥ 0, 0 at a singularity)."""
        return float(np.prod(self.singular_values(q)))

    def manipulability(self, q):
        """Yoshikawa's measure of the full Jacobian: √det(J Jᵀ) (n ≥ 6) or √det(Jᵀ J) (n < 6)."""
        return float(np.prod(np.linalg.svd(self.jacobian(q), compute_uv=False)[:min(6, self.n)]))

    def is_singular(self, q, tol=1e-3):
        """σmin/σmax of the task Jacobian below tol."""
        s = self.singular_values(q)
        return bool(s[-1] <= tol * s[0]) if s[0] > 0 else True

    def ik(self, pose, seed=None, **options):
        """Inverse kinematics of the tip (a 4x4 pose in base_link): ``modbot_kdl.ik.solve``."""
        from modbot_kdl.ik import solve
        return solve(self, pose, seed=seed, **options)

    # dynamics
    def rnea(self, q, qd, qdd, f_ext=None):
        """Inverse dynamics τ = M q̈ + C q̇ + G (eq. 3.41) by recursive Newton-Euler (KDL RNE).

        ``f_ext``: an optional wrench (fx, fy, fz, tx, ty, tz) that the environment applies to the
        tip, in base_link axes at the tip origin.
        """
        if f_ext is not None:
            try:
                f = np.array([float(x) for x in f_ext])
            except (TypeError, ValueError):
                f = None
            if f is None or len(f) != 6 or not np.all(np.isfinite(f)):
                raise ModelError(f"f_ext must be 6 finite numbers (fx fy fz tx ty tz), got {f_ext!r}")
            return self._c.rnea(*self._checked(q, qd, qdd), f)
        try:
            return self._c.rnea(q, qd, qdd)
        except (TypeError, ValueError):
            return self._c.rnea(*self._checked(q, qd, qdd))

    def mass_matrix(self, q):
        """Joint-space inertia matrix M(q) (eq. 3.50), symmetric positive definite."""
        try:
            return self._c.mass_matrix(q)
        except (TypeError, ValueError):
            return self._c.mass_matrix(*self._checked(q))

    def coriolis(self, q, qd):
        """Coriolis and centrifugal torques C(q, q̇) q̇ (eq. 3.53's second term)."""
        try:
            return self._c.coriolis(q, qd)
        except (TypeError, ValueError):
            return self._c.coriolis(*self._checked(q, qd))

    def gravity(self, q):
        """Gravity torques G(q) (eq. 3.53's last term), gravity along ``gravity_vector``."""
        try:
            return self._c.gravity(q)
        except (TypeError, ValueError):
            return self._c.gravity(*self._checked(q))


def per_model(factory):
    """``factory(model)`` made once per `RobotModel` and kept while the model lives (the solvers'
    KDL objects and precomputed geometry belong to one chain)."""
    cache = weakref.WeakKeyDictionary()

    def get(model):
        value = cache.get(model)
        if value is None:
            value = cache[model] = factory(model)
        return value
    return get
