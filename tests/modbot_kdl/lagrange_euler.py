"""An independent numpy Lagrange–Euler model (thesis eqs. 3.43–3.54), to cross-check KDL's RNE.

Built straight from the URDF tree: every link with mass rides on the last actuated joint above
it (joints off the base→tip path held at zero). D(q) = Σ Jvᵀ m Jv + Jwᵀ I Jw (eq. 3.50); the
Coriolis term from the Christoffel symbols of D (eq. 3.53), with ∂D/∂q by central differences;
G(q) = −Σ m Jvᵀ g from the potential of eq. 3.51.
"""
import math

import numpy as np
from urdf_parser_py.urdf import URDF

from modbot_description.library import pose

G = np.array([0.0, 0.0, -9.81])


def _rot(axis, angle):
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    T = np.eye(4)
    T[:3, :3] = np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K
    return T


class LagrangeEuler:
    def __init__(self, xml, base_link, tip_link, payload=None):
        self.robot = URDF.from_xml_string(xml)
        path = self.robot.get_chain(base_link, tip_link, joints=True, links=False)
        self.actuated = [n for n in path if self.robot.joint_map[n].type in ("revolute", "prismatic", "continuous")]
        self.base, self.tip, self.payload = base_link, tip_link, payload
        self.children = {}
        for j in self.robot.joints:
            self.children.setdefault(j.parent, []).append(j)

    def _bodies(self, q):
        """(mass, com, inertia in base axes, index of the carrying joint) per massive link, and joint axes."""
        qmap = dict(zip(self.actuated, q))
        bodies, axes = [], {}

        def walk(link, T, carrier):
            inertial = self.robot.link_map[link].inertial
            if inertial is not None and inertial.mass:
                Tc = T @ pose(inertial.origin.xyz, inertial.origin.rpy)
                i = inertial.inertia
                I = np.array([[i.ixx, i.ixy, i.ixz], [i.ixy, i.iyy, i.iyz], [i.ixz, i.iyz, i.izz]])
                bodies.append((inertial.mass, Tc[:3, 3], Tc[:3, :3] @ I @ Tc[:3, :3].T, carrier))
            if link == self.tip and self.payload:
                bodies.append((self.payload, T[:3, 3], np.zeros((3, 3)), carrier))
            for j in self.children.get(link, []):
                Tj = T @ pose(j.origin.xyz, j.origin.rpy)
                c = carrier
                if j.name in qmap:
                    axis = np.array(j.axis) / np.linalg.norm(j.axis)
                    k = self.actuated.index(j.name)
                    axes[k] = (Tj[:3, 3], Tj[:3, :3] @ axis, j.type == "prismatic")
                    if j.type == "prismatic":
                        Tj = Tj @ pose(tuple(axis * qmap[j.name]))
                    else:
                        Tj = Tj @ _rot(axis, qmap[j.name])
                    c = k
                walk(j.child, Tj, c)

        walk(self.base, np.eye(4), -1)
        return bodies, axes

    def _jacobians(self, q):
        bodies, axes = self._bodies(q)
        n = len(self.actuated)
        out = []
        for m, com, I, carrier in bodies:
            Jv, Jw = np.zeros((3, n)), np.zeros((3, n))
            for k in range(carrier + 1):
                o, z, prismatic = axes[k]
                if prismatic:
                    Jv[:, k] = z
                else:
                    Jv[:, k] = np.cross(z, com - o)
                    Jw[:, k] = z
            out.append((m, I, Jv, Jw))
        return out

    def D(self, q):
        n = len(self.actuated)
        D = np.zeros((n, n))
        for m, I, Jv, Jw in self._jacobians(q):
            D += m * Jv.T @ Jv + Jw.T @ I @ Jw
        return D

    def G(self, q):
        g = np.zeros(len(self.actuated))
        for m, _, Jv, _ in self._jacobians(q):
            g -= m * Jv.T @ G
        return g

    def C(self, q, qd, h=1e-6):
        n = len(self.actuated)
        dD = []
        for k in range(n):
            e = np.zeros(n)
            e[k] = h
            dD.append((self.D(q + e) - self.D(q - e)) / (2 * h))
        c = np.zeros(n)
        for i in range(n):
            for j in range(n):
                for k in range(n):
                    c[i] += 0.5 * (dD[k][i, j] + dD[j][i, k] - dD[i][k, j]) * qd[j] * qd[k]
        return c

    def tau(self, q, qd, qdd):
        q, qd, qdd = (np.asarray(x, dtype=float) for x in (q, qd, qdd))
        return self.D(q) @ qdd + self.C(q, qd) + self.G(q)
