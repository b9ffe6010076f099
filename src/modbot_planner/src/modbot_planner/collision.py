"""Collision checking of the arm against itself and the planning scene (thesis §5.4.2).

One pybullet DIRECT client per checker holds the robot (loaded with self-collision on) and one
static body per world object. What counts as a collision:

* **self**: a pair of robot links (or an attached object and a link) that the allowed collision
  matrix (``modbot_description.acm``, MoveIt's Setup Assistant rules) leaves enabled, penetrating
  deeper than ``tolerance`` (2 mm: Bullet reports about −1 mm for shapes that only touch, the
  ACM's own criterion). Disabled pairs are switched off inside Bullet
  (``setCollisionFilterPair``), so they cost nothing and can never report. So are pairs that
  move as one body while the fingers are held (the gripper's links: the ACM samples the servo,
  and a closed four-bar's l3 and l4 overlap near their shared pivot), since no q can change them;
* **world**: a robot link closer than ``padding`` (default 1 cm) to a world object, except the
  object's ``touch_links``; an attached object may touch the world (a part lying on the table when
  it is grasped) but not penetrate it deeper than ``tolerance``.

An attached object becomes a link of the robot (a fixed joint on its link), so it moves with the
link and is checked like one; its ``touch_links`` (default: the links rigidly joined to its link,
for the gripper its body and fingers) are allowed to touch it. Joints outside the planned chain
(the gripper's passive finger joints) are held at ``held`` angles (default 0: the open pose).

A validity check (``is_valid``) is: set the joints, ``performCollisionDetection`` +
``getContactPoints`` for the self pairs, then for each world object whose box (grown by the
padding) the robot's broadphase boxes overlap (``getOverlappingObjects``, ~1 µs) one
``getClosestPoints`` (~10 µs); world bodies are masked out of the broadphase pairs, and the
contact breaking threshold is 1 mm: about 88 µs a state on arm_6dof.

**Many states at once** (``valid_batch``, ``first_invalid``, ``motion_valid``, ``check_motion``,
and ``certify`` in planner.py): the box bounds of boxes.py (a compiled kernel), built from the
same URDF, ACM pairs, padding and touch links, decide every state they can prove free or in
collision, and pybullet checks the few (about 3 % of random states) they leave undecided. The
bounds are conservative — FREE only when every pair's lower distance bound clears its threshold,
HIT only when an upper bound fails it — so the answers are exactly ``is_valid``'s, many times
cheaper (bench/planning_bench.py; docs/RESULTS.md). With attached objects the bounds are off and
pybullet checks every state.

Motion checks bound how far any point of the robot can move: a joint step Δq moves no point more
than Σ rᵢ|Δqᵢ|, rᵢ the largest distance from joint i's origin to geometry beyond it (``radii``,
from the chain's fixed lengths, valid for every q). ``check_motion`` checks states at most
``max_step`` (5 mm) apart in that bound — finer, and with a stated guarantee, than the planner's
own ``longest_valid_segment_fraction`` (see planning.py), which the planner's results are
certified against. ``motion_valid`` checks the same states (at the step asked for) in one batch,
with the padding grown by half their spacing in between, so that no state between them comes
closer to a world object than the padding (the planner's motion checks; issue 19).
"""
import math
import os
import tempfile
import weakref
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import Optional, Tuple

import numpy as np

from modbot_description.acm import CONTACT_TOLERANCE, _quiet_stdout
from modbot_description.robot import RobotDescription
from modbot_kdl.transforms import matrix_quaternion, matrix_rpy
from modbot_planner.boxes import FREE, HIT, UNKNOWN, BoxModel
from modbot_planner.errors import PlanningError
from modbot_planner.scene import Box, Cylinder, Plane, PlanningScene, Sphere

with _quiet_stdout():                   # pybullet prints its build time on import
    import pybullet

DEFAULT_PADDING = 0.01      # m between robot links and world objects
DEFAULT_MAX_STEP = 0.005    # m: the largest motion of any robot point between two checked states
ATTACHED_PREFIX = "attached:"
MOTION_BATCH = 64           # states of a motion checked per call: the first collision ends the check early


@dataclass(frozen=True)
class Contact:
    """Two colliding (or nearest) bodies and their signed distance (m, negative = penetration)."""
    a: str
    b: str
    distance: float

    def __str__(self):
        return f"{self.a} – {self.b} ({self.distance * 1e3:+.1f} mm)"


@dataclass(frozen=True)
class MotionCollision:
    """Where a motion first collides: fraction along it, the state and the colliding pairs."""
    fraction: float
    q: np.ndarray
    contacts: Tuple[Contact, ...]

    def pairs(self):
        return ", ".join(f"{c.a} – {c.b}" for c in self.contacts)


def _xyz_rpy(T):
    return " ".join(repr(float(x)) for x in T[:3, 3]), " ".join(repr(float(x)) for x in matrix_rpy(T[:3, :3]))


def _geometry_xml(shape):
    if isinstance(shape, Box):
        return "box", {"size": " ".join(repr(s) for s in shape.size)}
    if isinstance(shape, Sphere):
        return "sphere", {"radius": repr(shape.radius)}
    return "cylinder", {"radius": repr(shape.radius), "length": repr(shape.length)}


class CollisionChecker:
    """Self- and world-collision checks of one robot in a pybullet DIRECT client of its own.

    ``urdf``: the robot's ``RobotDescription`` (or its URDF XML); ``joint_names``: the planned joints, in the order of q;
    ``acm``: a ``modbot_description.acm.CollisionMatrix``; ``scene``: a ``PlanningScene`` (read
    again whenever its ``version`` changes); ``held``: angles (rad) of the other movable joints.
    """

    def __init__(self, urdf, joint_names, acm, scene=None, held=None, padding=DEFAULT_PADDING,
                 tolerance=CONTACT_TOLERANCE, max_step=DEFAULT_MAX_STEP):
        if not (padding >= 0 and math.isfinite(padding)):
            raise PlanningError(f"padding must be a finite distance ≥ 0 m, got {padding!r}")
        self.description = urdf if isinstance(urdf, RobotDescription) else RobotDescription(urdf)
        self.urdf = urdf = self.description.urdf
        self.joint_names = list(joint_names)
        self.n = len(self.joint_names)
        self.acm = acm
        self.scene = scene if scene is not None else PlanningScene()
        self.padding = float(padding)
        self.tolerance = float(tolerance)
        self.max_step = float(max_step)
        self.checks = 0                       # validity checks made (is_valid / contacts)
        root = ET.fromstring(urdf)
        self.link_names = [link.get("name") for link in root.findall("link")]
        movable = {j.get("name"): j for j in root.findall("joint") if j.get("type") in ("revolute", "prismatic", "continuous")}
        missing = [j for j in self.joint_names if j not in movable]
        if missing:
            raise PlanningError(f"joints {', '.join(missing)} are not movable joints of the URDF")
        self.held = {}
        for name, j in movable.items():
            if name not in self.joint_names:
                lim = j.find("limit")
                lo = float(lim.get("lower", 0.0)) if lim is not None else 0.0
                hi = float(lim.get("upper", 0.0)) if lim is not None else 0.0
                self.held[name] = min(max(0.0, lo), hi) if lo <= hi else 0.0
        self.set_held(held or {})
        with _quiet_stdout():
            self._client = pybullet.connect(pybullet.DIRECT)
        # contacts are only needed below 0 m: a small breaking threshold saves ~25 % of the broadphase work
        pybullet.setPhysicsEngineParameter(contactBreakingThreshold=0.001, physicsClientId=self._client)
        self._finalizer = weakref.finalize(self, pybullet.disconnect, self._client)
        self._body = None
        self._boxes = None
        self._world = {}             # pybullet body id -> world object
        self._synced = None
        self._attached_key = None
        self._sync()

    def close(self):
        """Disconnect the pybullet client (also done when the checker is garbage-collected)."""
        self._finalizer()

    # --- the pybullet world ------------------------------------------------------------------
    def set_held(self, positions):
        """Angles (rad) for joints outside the planned chain, e.g. the finger joints of a closed gripper."""
        unknown = [j for j in positions if j not in self.held]
        if unknown:
            raise PlanningError(f"cannot hold {', '.join(unknown)}: not a movable joint outside the planned chain "
                                f"({', '.join(sorted(self.held)) or 'none'})")
        self.held.update({j: float(v) for j, v in positions.items()})
        if getattr(self, "_body", None) is not None:
            self._apply_held()
        if getattr(self, "_boxes", None) is not None:
            self._boxes.set_held(self.held)

    def _apply_held(self):
        for name, v in self.held.items():
            pybullet.resetJointState(self._body, self._joint_index[name], v, physicsClientId=self._client)

    def _sync(self):
        """Mirror the scene into pybullet (only what changed)."""
        if self._synced == self.scene.version:
            return
        key = tuple(sorted((o.name, o.link, repr(o.shape), o.pose.tobytes(), o.touch_links)
                           for o in self.scene.attached.values()))
        if key != self._attached_key:
            self._load_robot()
            self._attached_key = key
        for body in self._world:
            pybullet.removeBody(body, physicsClientId=self._client)
        self._world, self._nearby = {}, []
        for obj in self.scene.world.values():
            body = self._add_body(obj)
            self._world[body] = obj
            self._nearby.append((body, obj, self._query_box(body, obj)))
        if self._boxes is not None:
            self._boxes.set_world(self.scene.world.values(), self.padding)
        self._synced = self.scene.version

    def _query_box(self, body, obj):
        """The object's box (lo, hi), which the robot's broadphase AABBs must overlap, grown by the
        padding, to come within the padding of it; None: always check."""
        if isinstance(obj.shape, Plane):
            if not np.allclose(obj.pose[:3, :3], np.eye(3)):
                return None
            return np.array([-1e6, -1e6, -1e6]), np.array([1e6, 1e6, float(obj.pose[2, 3])])
        lo, hi = pybullet.getAABB(body, -1, physicsClientId=self._client)
        return np.array(lo), np.array(hi)

    def _add_body(self, obj):
        c = self._client
        s = obj.shape
        if isinstance(s, Box):
            shape = pybullet.createCollisionShape(pybullet.GEOM_BOX, halfExtents=[0.5 * x for x in s.size], physicsClientId=c)
        elif isinstance(s, Sphere):
            shape = pybullet.createCollisionShape(pybullet.GEOM_SPHERE, radius=s.radius, physicsClientId=c)
        elif isinstance(s, Cylinder):
            shape = pybullet.createCollisionShape(pybullet.GEOM_CYLINDER, radius=s.radius, height=s.length, physicsClientId=c)
        else:
            shape = pybullet.createCollisionShape(pybullet.GEOM_PLANE, planeNormal=[0, 0, 1], physicsClientId=c)
        body = pybullet.createMultiBody(0.0, shape, basePosition=obj.pose[:3, 3].tolist(),
                                        baseOrientation=matrix_quaternion(obj.pose), physicsClientId=c)
        pybullet.setCollisionFilterGroupMask(body, -1, 0, 0, physicsClientId=c)   # out of the broadphase
        return body

    def _robot_xml(self):
        """The URDF with every attached object as a fixed link on its link."""
        if not self.scene.attached:
            return self.urdf
        root = ET.fromstring(self.urdf)
        for obj in self.scene.attached.values():
            if obj.link not in self.link_names:
                raise PlanningError(f"cannot attach '{obj.name}' to '{obj.link}': no such link "
                                    f"(links: {', '.join(self.link_names)})")
            name = ATTACHED_PREFIX + obj.name
            link = ET.SubElement(root, "link", name=name)
            inertial = ET.SubElement(link, "inertial")
            ET.SubElement(inertial, "mass", value="0.001")
            ET.SubElement(inertial, "inertia", ixx="1e-7", iyy="1e-7", izz="1e-7", ixy="0", ixz="0", iyz="0")
            col = ET.SubElement(link, "collision")
            xyz, rpy = _xyz_rpy(obj.pose)
            ET.SubElement(col, "origin", xyz=xyz, rpy=rpy)
            kind, attrs = _geometry_xml(obj.shape)
            ET.SubElement(ET.SubElement(col, "geometry"), kind, **attrs)
            joint = ET.SubElement(root, "joint", name=name + ":joint", type="fixed")
            ET.SubElement(joint, "parent", link=obj.link)
            ET.SubElement(joint, "child", link=name)
            ET.SubElement(joint, "origin", xyz="0 0 0", rpy="0 0 0")
        return ET.tostring(root, encoding="unicode")

    def _load_robot(self):
        c = self._client
        if self._body is not None:
            pybullet.removeBody(self._body, physicsClientId=c)
        with tempfile.NamedTemporaryFile("w", suffix=".urdf", delete=False) as f:
            f.write(self._robot_xml())
        try:
            with _quiet_stdout():
                self._body = pybullet.loadURDF(
                    f.name, useFixedBase=True, physicsClientId=c,
                    flags=pybullet.URDF_USE_SELF_COLLISION | pybullet.URDF_USE_SELF_COLLISION_INCLUDE_PARENT)
        finally:
            os.unlink(f.name)
        body = self._body
        self._index_link = {-1: pybullet.getBodyInfo(body, physicsClientId=c)[0].decode()}
        self._joint_index, parent = {}, {}
        for i in range(pybullet.getNumJoints(body, physicsClientId=c)):
            info = pybullet.getJointInfo(body, i, physicsClientId=c)
            self._index_link[i] = info[12].decode()
            self._joint_index[info[1].decode()] = i
            parent[i] = info[16]
        self._link_index = {v: k for k, v in self._index_link.items()}
        self._names = {i: (name[len(ATTACHED_PREFIX):] if name.startswith(ATTACHED_PREFIX) else name)
                       for i, name in self._index_link.items()}
        self._attached_links = {i for i, name in self._index_link.items() if name.startswith(ATTACHED_PREFIX)}
        self._arm = [self._joint_index[j] for j in self.joint_names]
        # the allowed collision matrix, and the attached objects' touch links, inside Bullet
        group = self.description.rigid_groups(self.joint_names)   # link -> its rigid group, e.g. the gripper
        rigid = {(a, b) for a, b in self.acm.enabled if group.get(a) is not None and b in group[a]}
        for a, b in list(self.acm.disabled) + sorted(rigid):
            if a in self._link_index and b in self._link_index:
                pybullet.setCollisionFilterPair(body, body, self._link_index[a], self._link_index[b], 0, physicsClientId=c)
        checked = [(a, b) for a, b in self.acm.enabled
                   if a in self._link_index and b in self._link_index and (a, b) not in rigid]
        self._self_pairs = [(self._link_index[a], self._link_index[b]) for a, b in checked]
        self._boxes = None           # the fast bounds: the robot without attached objects (boxes.py)
        if not self.scene.attached:
            try:
                self._boxes = BoxModel(self.urdf, self.joint_names, self.held, checked, self.tolerance)
            except ValueError:       # a mesh or a prismatic joint: pybullet alone
                pass
        geometric = [i for i in self._index_link if i not in self._attached_links
                     and pybullet.getCollisionShapeData(body, i, physicsClientId=c)]
        self._touch = {}             # pybullet link index of an attached object -> allowed link indices
        for obj in self.scene.attached.values():
            i = self._link_index[ATTACHED_PREFIX + obj.name]
            allowed = {self._link_index[l] for l in obj.touch_links if l in self._link_index} | {self._link_index[obj.link]}
            self._touch[i] = allowed
            for k in allowed:
                pybullet.setCollisionFilterPair(body, body, i, k, 0, physicsClientId=c)
            self._self_pairs += [(i, k) for k in geometric if k not in allowed]
        self._attached_pairs = [(a, b) for a in self._attached_links for b in self._attached_links if a < b]
        self._self_pairs += self._attached_pairs
        self._apply_held()
        self._radii = self._lever_arms(parent)

    def _lever_arms(self, parent):
        """rᵢ: a bound on the distance from joint i's origin to any geometry beyond it, for every q."""
        c, body = self._client, self._body
        pybullet.resetJointStatesMultiDof(body, self._arm, [[0.0]] * self.n, physicsClientId=c)
        origin = {i: np.array(pybullet.getLinkState(body, i, computeForwardKinematics=True, physicsClientId=c)[4])
                  for i in self._index_link if i >= 0}
        arm = set(self._arm)
        radii = np.zeros(self.n)
        for link in self._index_link:
            if link < 0 or not pybullet.getCollisionShapeData(body, link, physicsClientId=c):
                continue
            lo, hi = (np.array(v) for v in pybullet.getAABB(body, link, physicsClientId=c))
            centre, rho = 0.5 * (lo + hi), 0.5 * float(np.linalg.norm(hi - lo))
            chain, k = [], link                       # the arm joints from the link down to the base
            while k >= 0:
                if k in arm:
                    chain.append(k)
                k = parent[k]
            reach = float(np.linalg.norm(centre - origin[chain[0]])) + rho if chain else 0.0
            for m, j in enumerate(chain):             # j = the m-th arm joint below the link
                if m:
                    reach += float(np.linalg.norm(origin[chain[m - 1]] - origin[j]))
                i = self._arm.index(j)
                radii[i] = max(radii[i], reach)
        return radii

    # --- queries -------------------------------------------------------------------------------
    @property
    def radii(self):
        """Per planned joint, the lever-arm bound rᵢ (m) of the motion checks."""
        self._sync()
        return self._radii.copy()

    def displacement_bound(self, dq):
        """The largest distance (m) any robot point can move along a joint-space step dq."""
        self._sync()
        return float(np.dot(self._radii, np.abs(dq)))

    def _set(self, q):
        if len(q) != self.n:
            raise PlanningError(f"a state needs {self.n} joint values ({', '.join(self.joint_names)}), got {len(q)}")
        pybullet.resetJointStatesMultiDof(self._body, self._arm, [[float(v)] for v in q], physicsClientId=self._client)

    def _collisions(self, q, first, margin=0.0):
        """The colliding pairs at q (the first only with ``first``); ``margin`` (m): kept from the
        world objects beyond the padding."""
        self._sync()
        self.checks += 1
        self._set(q)
        c, body, names, tol = self._client, self._body, self._names, -self.tolerance
        padding = self.padding + margin
        hits = []
        pybullet.performCollisionDetection(physicsClientId=c)
        for p in pybullet.getContactPoints(body, body, physicsClientId=c):
            if p[8] < tol and p[3] != p[4]:
                hits.append(Contact(names[p[3]], names[p[4]], p[8]))
                if first:
                    return hits
        grow = padding + 0.001
        for wbody, obj, box in self._nearby:
            if box is not None:              # broadphase first: ~1 µs, where getClosestPoints takes ~10
                near = pybullet.getOverlappingObjects((box[0] - grow).tolist(), (box[1] + grow).tolist(),
                                                      physicsClientId=c)
                if not near or all(b != body for b, _ in near):
                    continue
            touch = obj.touch_links
            for p in pybullet.getClosestPoints(body, wbody, padding, physicsClientId=c):
                link = p[3]
                limit = tol if link in self._attached_links else padding
                if p[8] < limit and names[link] not in touch:
                    hits.append(Contact(names[link], obj.name, p[8]))
                    if first:
                        return hits
        return hits

    def is_valid(self, q):
        """True when q is free of self- and world collisions (joint limits are not checked here)."""
        return not self._collisions(q, True)

    def valid_batch(self, Q):
        """``is_valid`` of every row of Q (N × n), as a bool array: the box bounds (boxes.py) decide
        what they can, pybullet the states they leave open; the same answers, many times faster."""
        self._sync()
        Q = np.asarray(Q, float).reshape(-1, self.n)
        if self._boxes is None:
            return np.array([self.is_valid(q) for q in Q], bool)
        status = self._boxes.classify(Q)
        valid = status == FREE
        for k in np.nonzero(status == UNKNOWN)[0]:
            valid[k] = self.is_valid(Q[k])
        self.checks += len(Q) - int(np.count_nonzero(status == UNKNOWN))
        return valid

    def first_invalid(self, Q, margin=0.0):
        """The index of the first row of Q (N × n) that is not ``is_valid``, None if all are: the
        box bounds classify the rows up to their first proven collision, pybullet decides the
        rows before it that they leave open, in order. ``margin`` (m): kept from the world
        objects beyond the padding (``motion_valid``)."""
        self._sync()
        Q = np.asarray(Q, float).reshape(-1, self.n)
        if self._boxes is None:
            return next((k for k, q in enumerate(Q) if self._collisions(q, True, margin)), None)
        status = self._boxes.classify(Q, stop_at_hit=True, margin=margin)
        self.checks += len(status) - int(np.count_nonzero(status == UNKNOWN))
        for k in np.nonzero(status != FREE)[0]:
            if status[k] == HIT or self._collisions(Q[k], True, margin):
                return int(k)
        return None

    def contacts(self, q):
        """Every colliding pair at q (one Contact per pair, the deepest point), deepest first."""
        best = {}
        for h in self._collisions(q, False):
            key = tuple(sorted((h.a, h.b)))
            if key not in best or h.distance < best[key].distance:
                best[key] = h
        return sorted(best.values(), key=lambda h: h.distance)

    def distance(self, q, max_distance=1.0, to=None):
        """The nearest checked pair at q: Contact with the signed distance (m) of their geometry
        (padding not subtracted); None if nothing is within ``max_distance``. ``to``: only pairs
        with this world object."""
        self._sync()
        if to is not None and to not in self.scene.world:
            raise PlanningError(f"no world object '{to}' (objects: {', '.join(self.scene.names()) or 'none'})")
        self._set(q)
        c, body, names = self._client, self._body, self._names
        best = None
        for a, b in (self._self_pairs if to is None else ()):
            for p in pybullet.getClosestPoints(body, body, max_distance, linkIndexA=a, linkIndexB=b, physicsClientId=c):
                if best is None or p[8] < best.distance:
                    best = Contact(names[a], names[b], p[8])
        for wbody, obj in self._world.items():
            if to is not None and obj.name != to:
                continue
            for p in pybullet.getClosestPoints(body, wbody, max_distance, physicsClientId=c):
                if names[p[3]] not in obj.touch_links and (best is None or p[8] < best.distance):
                    best = Contact(names[p[3]], obj.name, p[8])
        return best

    def link_pose(self, q, link):
        """4x4 pose of any robot link (chain or not) in base_link at q."""
        self._sync()
        if link not in self._link_index:
            raise PlanningError(f"no link '{link}' (links: {', '.join(self.link_names)})")
        i = self._link_index[link]
        T = np.eye(4)
        if i >= 0:
            self._set(q)
            s = pybullet.getLinkState(self._body, i, computeForwardKinematics=True, physicsClientId=self._client)
            T[:3, :3] = np.array(pybullet.getMatrixFromQuaternion(s[5])).reshape(3, 3)
            T[:3, 3] = s[4]
        return T

    def check_motion(self, q_a, q_b, max_step=None, include_start=False) -> Optional[MotionCollision]:
        """The first collision along the joint-space line q_a → q_b, None if it is free.

        States are checked in order at most ``max_step`` (m, default 5 mm) of robot motion apart
        (the ``displacement_bound``); q_b is always checked, q_a only with ``include_start``.
        """
        q_a, q_b = np.asarray(q_a, float), np.asarray(q_b, float)
        steps = max(1, int(math.ceil(self.displacement_bound(q_b - q_a) / (max_step or self.max_step))))
        for k0 in range(0 if include_start else 1, steps + 1, MOTION_BATCH):
            f = np.arange(k0, min(k0 + MOTION_BATCH, steps + 1)) / steps
            Q = q_a + f[:, None] * (q_b - q_a)
            k = self.first_invalid(Q)
            if k is not None:
                return MotionCollision(float(f[k]), Q[k], tuple(self.contacts(Q[k])))
        return None

    def motion_valid(self, q_a, q_b, max_step=None):
        """True when every state of the line q_a → q_b keeps the padding from the world objects
        (and q_b, as ``check_motion``, is valid): the states spaced as in ``check_motion``, h of
        robot motion apart, keep the padding + h/2 — any state between two of them is within h/2
        of one (the ``displacement_bound``). The planner's motion checks, so that certification
        (other states of the same line) finds no world collision between them (issue 19): only
        within h/2 of q_a or q_b, which keep the bare padding, can a state come closer."""
        q_a, q_b = np.asarray(q_a, float), np.asarray(q_b, float)
        bound = self.displacement_bound(q_b - q_a)
        steps = max(1, int(math.ceil(bound / (max_step or self.max_step))))
        Q = q_a + (np.arange(1, steps + 1) / steps)[:, None] * (q_b - q_a)
        return self.first_invalid(Q[:-1], 0.5 * bound / steps) is None and self.first_invalid(Q[-1:]) is None

    def describe(self, q):
        """'a – b, c – d' for the colliding pairs at q ('' when free)."""
        return ", ".join(f"{h.a} – {h.b}" for h in self.contacts(q))
