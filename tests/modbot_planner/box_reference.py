"""The numpy reference of the box bounds (boxes.py's classification before the compiled kernel of
issue 19): ``classify(model, Q)`` of a ``boxes.BoxModel``, which the tests compare the kernel with."""
import numpy as np

from modbot_planner.boxes import FREE, HIT, UNKNOWN, _skew

_CORNERS = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
_I = np.repeat(np.arange(3), 3)             # the 9 edge axes A_i × B_j
_J = np.tile(np.arange(3), 3)


def separation(cA, RA, hA, cB, RB, hB):
    """Largest separation of two oriented boxes over the 15 separating axes, per row (m): a lower
    bound of their distance, minus their penetration depth when they overlap (boxes: exactly)."""
    RAt = np.swapaxes(RA, 1, 2)
    C = RAt @ RB                                       # C_ij = A_i · B_j
    A = np.abs(C) + 1e-12
    t = (RAt @ (cB - cA)[:, :, None])[..., 0]          # B's centre in A's frame
    face_a = np.abs(t) - hA - (A @ hB[:, :, None])[..., 0]
    face_b = np.abs((t[:, None, :] @ C)[:, 0]) - (hA[:, None, :] @ A)[:, 0] - hB
    i1, i2, j1, j2 = (_I + 1) % 3, (_I + 2) % 3, (_J + 1) % 3, (_J + 2) % 3
    edge = (np.abs(t[:, i2] * C[:, i1, _J] - t[:, i1] * C[:, i2, _J])
            - hA[:, i1] * A[:, i2, _J] - hA[:, i2] * A[:, i1, _J]
            - hB[:, j1] * A[:, _I, j2] - hB[:, j2] * A[:, _I, j1])
    norm = np.sqrt(np.maximum(1.0 - C[:, _I, _J] ** 2, 0.0))
    edge = np.where(norm > 1e-6, edge / np.maximum(norm, 1e-6), -np.inf)
    return np.max(np.concatenate([face_a, face_b, edge], axis=1), axis=1)


def point_box(p, c, R, h):
    """Distance (m, 0 inside) from points p (m, k, 3) to boxes (c, R, h) (m, ...)."""
    local = np.einsum("mji,mkj->mki", R, p - c[:, None, :])
    return np.linalg.norm(np.maximum(np.abs(local) - h[:, None, :], 0.0), axis=2)


def corner_distance(cA, RA, hA, cB, RB, hB):
    """The nearest corner of either box to the other box (m): an upper bound of their distance."""
    pa = cA[:, None, :] + np.einsum("mij,mkj->mki", RA, _CORNERS * hA[:, None, :])
    pb = cB[:, None, :] + np.einsum("mij,mkj->mki", RB, _CORNERS * hB[:, None, :])
    return np.minimum(point_box(pa, cB, RB, hB).min(axis=1), point_box(pb, cA, RA, hA).min(axis=1))


def poses(model, Q):
    """Body rotations (N, B, 3, 3) and shape centres (N, G, 3) at the states Q (N, n)."""
    Q = np.asarray(Q, float).reshape(-1, model.n)
    N = len(Q)
    R = [np.broadcast_to(np.eye(3), (N, 3, 3))]
    p = [np.zeros((N, 3))]
    for parent, origin, axis, column in model._bodies:
        K = _skew(axis)
        s, c = np.sin(Q[:, column])[:, None, None], np.cos(Q[:, column])[:, None, None]
        R.append(R[parent] @ (origin[:3, :3] @ (np.eye(3) + s * K + (1 - c) * (K @ K))))
        p.append(p[parent] + R[parent] @ origin[:3, 3])
    centres = np.empty((N, len(model.links), 3))
    for body in sorted(set(model._body)):
        shapes = np.nonzero(model._body == body)[0]
        centres[:, shapes] = p[body][:, None, :] + np.swapaxes(R[body] @ model._local[shapes, :3, 3].T, 1, 2)
    return np.stack(R, axis=1), centres


def _rotations(model, Rb, s, g):
    """World rotations of shapes g at states s (arrays of equal length)."""
    return Rb[s, model._body[g]] @ model._local[g, :3, :3]


def classify(model, Q):
    """FREE, HIT or UNKNOWN for each state of Q (N, n)."""
    Rb, cg = poses(model, Q)
    N = len(cg)
    hit = np.zeros(N, bool)
    unknown = np.zeros(N, bool)
    pad, tol = model.padding, -model.tolerance
    rho, core_radius = np.linalg.norm(model._outer, axis=1), model._inner.min(axis=1)
    for normal, offset, keep in model._planes:             # exact: a box's lowest corner
        g = np.nonzero(keep)[0]
        height = cg[:, g] @ normal - offset
        reach = np.abs((normal @ Rb)[:, model._body[g], None, :] @ model._local[g, :3, :3])[:, :, 0]
        hit |= (height - np.sum(reach * model._inner[g], axis=2) < pad).any(axis=1)
        unknown |= (height - np.sum(reach * model._outer[g], axis=2) < pad).any(axis=1)
    for ia, ib in [model._self.T] if len(model._self) else []:   # all self pairs in one pass
        rows = np.nonzero(~hit)[0]
        D = cg[rows][:, ia] - cg[rows][:, ib]
        d2 = np.einsum("npi,npi->np", D, D)
        core = np.maximum(core_radius[ia] + core_radius[ib] + tol, 0.0)
        hit[rows[(d2 < core * core).any(axis=1)]] = True
        reach = rho[ia] + rho[ib] + tol
        s, k = np.nonzero(d2 < reach * reach)
        s = rows[s]
        keep = ~hit[s]
        s, a, b = s[keep], ia[k[keep]], ib[k[keep]]
        if len(s):
            RA, RB = _rotations(model, Rb, s, a), _rotations(model, Rb, s, b)
            lower = separation(cg[s, a], RA, model._outer[a], cg[s, b], RB, model._outer[b])
            close = lower < tol
            s, a, b = s[close], a[close], b[close]
            upper = separation(cg[s, a], RA[close], model._inner[a], cg[s, b], RB[close], model._inner[b])
            hit[s[upper < tol]] = True
            unknown[s] = True
    for centre, radius, keep in model._spheres:
        g = np.nonzero(keep)[0]
        s, k = np.nonzero((np.linalg.norm(cg[:, g] - centre, axis=2) < rho[g] + radius + pad) & ~hit[:, None])
        if len(s):
            a = g[k]
            c = np.broadcast_to(centre, (len(s), 1, 3))
            RA = _rotations(model, Rb, s, a)
            lower = point_box(c, cg[s, a], RA, model._outer[a])[:, 0] - radius
            upper = point_box(c, cg[s, a], RA, model._inner[a])[:, 0] - radius
            hit[s[upper < pad]] = True
            unknown[s[lower < pad]] = True
    for centre, rotation, outer, inner, keep in model._boxes:
        g = np.nonzero(keep)[0]
        reach = rho[g] + float(np.linalg.norm(outer)) + pad
        D = cg[:, g] - centre
        s, k = np.nonzero((np.einsum("ngi,ngi->ng", D, D) < reach * reach) & ~hit[:, None])
        if len(s):
            a = g[k]
            m = len(s)
            RA = _rotations(model, Rb, s, a)
            cB, RB = np.broadcast_to(centre, (m, 3)), np.broadcast_to(rotation, (m, 3, 3))
            lower = separation(cg[s, a], RA, model._outer[a], cB, RB, np.broadcast_to(outer, (m, 3)))
            close = lower < pad
            s, a, RA, cB, RB = s[close], a[close], RA[close], cB[close], RB[close]
            hB = np.broadcast_to(inner, (len(s), 3))
            upper = separation(cg[s, a], RA, model._inner[a], cB, RB, hB)
            far = upper >= 0
            upper[far] = corner_distance(cg[s[far], a[far]], RA[far], model._inner[a[far]], cB[far], RB[far], hB[far])
            hit[s[upper < pad]] = True
            unknown[s] = True
    return np.where(hit, HIT, np.where(unknown, UNKNOWN, FREE))
