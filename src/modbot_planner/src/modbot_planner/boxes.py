"""Collision bounds for many states at once: the arm as oriented boxes (issue 19).

Every collision shape of the URDF and of the scene becomes two oriented boxes: an **outer** one
that contains the shape as Bullet sees it (grown by ``MARGIN``: Bullet's hull of a URDF cylinder
carries a 1 mm collision margin) and an **inner** one inside it (shrunk by ``MARGIN``; a
cylinder's inscribed square prism). For a pair of shapes

* the separating-axis test of the outer boxes (15 axes, Ericson, *Real-Time Collision Detection*
  §4.4.1) bounds their distance from **below** — and is exactly the penetration depth when the
  boxes overlap, the minimum overlap over those axes;
* the inner boxes bound it from **above**: their own overlap, or else the nearest of their
  corners to the other box.

A plane (half-space) gets the exact signed distance of each box's support point, a sphere the
distance of its centre. With the rules of ``CollisionChecker`` (self pairs: penetration deeper
than ``tolerance``; world: closer than ``padding``, except the object's touch links) each state is
then ``FREE`` (every pair's lower bound clears its threshold), ``HIT`` (some pair's upper bound
does not) or ``UNKNOWN``: the caller asks the exact model (pybullet) about those.

FREE is a proof (every bound is conservative: Bullet's shape lies inside the outer box), so a
caller may take it without asking pybullet; so is HIT. Bounding spheres drop the far pairs first,
so the separating-axis tests run only on close ones. ``BoxModel`` turns the URDF (fixed joints,
held joints at their angles) and the scene into arrays; the compiled kernel ``modbot_planner._boxes``
(src/boxes_kernel.cpp) runs the forward kinematics of the tree, the sphere and separating-axis
tests for each state, stopping at a state's first proven collision.
"""
import math
import xml.etree.ElementTree as ET

import numpy as np

from modbot_description.library import pose
from modbot_planner._boxes import Kernel
from modbot_planner.scene import Box, Cylinder, Plane, Sphere

FREE, HIT, UNKNOWN = 0, 1, 2
MARGIN = 0.0015            # m: Bullet's 1 mm URDF collision margin + the 32-gon of its cylinders + rounding
_INSCRIBED = math.cos(math.pi / 4) * math.cos(math.pi / 32)   # the square inside Bullet's 32-gon


def shape_boxes(shape):
    """(outer, inner) half extents (m) of a Box, Cylinder (axis z) or Sphere centred on its frame."""
    if isinstance(shape, Box):
        h = 0.5 * np.asarray(shape.size, float)
        return h + MARGIN, np.maximum(h - MARGIN, 0.0)
    if isinstance(shape, Cylinder):
        r, half = shape.radius, 0.5 * shape.length
        return (np.array([r, r, half]) + MARGIN,
                np.maximum(np.array([_INSCRIBED * r, _INSCRIBED * r, half]) - MARGIN, 0.0))
    r = shape.radius
    return np.full(3, r + MARGIN), np.full(3, max(r / math.sqrt(3.0) - MARGIN, 0.0))


def _urdf_shape(geometry):
    g = geometry[0]
    if g.tag == "box":
        return Box(tuple(float(x) for x in g.get("size").split()))
    if g.tag == "cylinder":
        return Cylinder(float(g.get("radius")), float(g.get("length")))
    if g.tag == "sphere":
        return Sphere(float(g.get("radius")))
    return None


def _origin(element):
    o = element.find("origin")
    if o is None:
        return np.eye(4)
    return pose([float(x) for x in o.get("xyz", "0 0 0").split()], [float(x) for x in o.get("rpy", "0 0 0").split()])


class BoxModel:
    """The URDF's collision shapes as boxes, for ``classify`` of many joint vectors at once.

    ``joint_names``: the columns of q; ``held``: angles of the other movable joints;
    ``self_pairs``: the link pairs to check against each other (the ACM's enabled pairs that can
    move relative to each other); ``tolerance``: the allowed self penetration (m).
    """

    def __init__(self, urdf, joint_names, held, self_pairs, tolerance):
        root = ET.fromstring(urdf)
        self._urdf = root
        self.joint_names = list(joint_names)
        self.n = len(self.joint_names)
        self.tolerance = float(tolerance)
        self._pairs = {frozenset(p) for p in self_pairs}
        self.set_held(held)
        self.set_world([], 0.0)

    def set_held(self, held):
        """Angles (rad) of the movable joints outside q: they fix the shapes on their links."""
        root = self._urdf
        children = {j.find("child").get("link") for j in root.findall("joint")}
        base = next(link.get("name") for link in root.findall("link") if link.get("name") not in children)
        by_parent = {}
        for j in root.findall("joint"):
            by_parent.setdefault(j.find("parent").get("link"), []).append(j)
        frame = {base: (0, np.eye(4))}           # link -> (body: 0 the base, i the child of _bodies[i - 1]; pose in it)
        self._bodies = []                        # per q_k: (parent body, joint origin in it, unit axis, k)
        todo = [base]
        while todo:
            parent = todo.pop()
            body, T = frame[parent]
            for j in by_parent.get(parent, ()):
                name, kind, child = j.get("name"), j.get("type"), j.find("child").get("link")
                if kind not in ("revolute", "continuous", "fixed"):
                    raise ValueError(f"joint '{name}': {kind} joints are not modelled")
                axis = np.array([0.0, 0.0, 0.0])
                if kind != "fixed":
                    a = j.find("axis")
                    axis = np.array([float(x) for x in (a.get("xyz") if a is not None else "1 0 0").split()])
                    axis = axis / np.linalg.norm(axis)
                if name in self.joint_names:
                    self._bodies.append((body, T @ _origin(j), axis, self.joint_names.index(name)))
                    frame[child] = (len(self._bodies), np.eye(4))
                else:
                    angle = float(held.get(name, 0.0))
                    K = _skew(axis)
                    rot = np.eye(4)
                    rot[:3, :3] = np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * (K @ K)
                    frame[child] = (body, T @ _origin(j) @ rot)
                todo.append(child)
        links, body, local, outer, inner = [], [], [], [], []
        for link in root.findall("link"):
            for col in link.findall("collision"):
                shape = _urdf_shape(col.find("geometry"))
                if shape is None:
                    raise ValueError(f"link '{link.get('name')}': only box, cylinder and sphere shapes are modelled")
                o, i = shape_boxes(shape)
                b, T = frame[link.get("name")]
                links.append(link.get("name"))
                body.append(b)
                local.append(T @ _origin(col))
                outer.append(o)
                inner.append(i)
        self.links = links                                   # the link of each shape
        self._body = np.array(body, int)
        self._local = np.array(local)
        self._outer, self._inner = np.array(outer), np.array(inner)
        ia, ib = [], []
        for a in range(len(links)):
            for b in range(a + 1, len(links)):
                if links[a] != links[b] and frozenset((links[a], links[b])) in self._pairs:
                    ia.append(a)
                    ib.append(b)
        self._self = np.array([ia, ib], int).T.reshape(-1, 2)     # the self pairs of shapes
        if hasattr(self, "padding"):
            self._build()

    def set_world(self, objects, padding):
        """The scene's world objects (``scene.WorldObject``s) and the padding (m) they keep."""
        self.padding = float(padding)
        self._planes, self._boxes, self._spheres = [], [], []
        for obj in objects:
            keep = np.array([link not in obj.touch_links for link in self.links])
            if isinstance(obj.shape, Plane):
                self._planes.append((obj.pose[:3, 2].copy(), float(obj.pose[:3, 2] @ obj.pose[:3, 3]), keep))
            elif isinstance(obj.shape, Sphere):
                self._spheres.append((obj.pose[:3, 3].copy(), obj.shape.radius, keep))
            else:
                o, i = shape_boxes(obj.shape)
                self._boxes.append((obj.pose[:3, 3].copy(), obj.pose[:3, :3].copy(), o, i, keep))
        self._build()

    def _build(self):
        """The compiled kernel (``modbot_planner._boxes``) of the current shapes, pairs and world."""
        G = len(self.links)

        def rows(items, k, shape, dtype=float):
            return np.array([item[k] for item in items], dtype).reshape((len(items),) + shape)

        bodies = self._bodies
        self._kernel = Kernel(
            self.n, rows(bodies, 0, (), int), rows(bodies, 3, (), int), rows(bodies, 1, (4, 4)), rows(bodies, 2, (3,)),
            self._body, self._local, self._outer, self._inner, self._self, self.tolerance,
            rows(self._planes, 0, (3,)), rows(self._planes, 1, ()), rows(self._planes, 2, (G,), np.uint8),
            rows(self._spheres, 0, (3,)), rows(self._spheres, 1, ()), rows(self._spheres, 2, (G,), np.uint8),
            rows(self._boxes, 0, (3,)), rows(self._boxes, 1, (3, 3)), rows(self._boxes, 2, (3,)),
            rows(self._boxes, 3, (3,)), rows(self._boxes, 4, (G,), np.uint8), self.padding)

    def classify(self, Q, stop_at_hit=False, margin=0.0):
        """FREE, HIT or UNKNOWN (int8) for each state of Q (N, n), by the compiled kernel;
        ``stop_at_hit``: only the states up to the first HIT (for motion checks); ``margin`` (m):
        kept from the world objects beyond the padding."""
        Q = np.asarray(Q, float).reshape(-1, self.n)
        return self._kernel.classify(Q, stop_at_hit, margin)


def _skew(a):
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
