"""Numeric inverse kinematics (thesis §3.3.2, §7.1.1 and Appendix C), and its benchmark.

Solvers, all on KDL's C++ solvers, all answering with an ``IKResult``:

* ``solve_kdl_nr`` — the thesis' solver, kept as the baseline: KDL ``ChainIkSolverPos_NR`` with
  ``ChainIkSolverVel_pinv`` (Newton-Raphson, SVD pseudo-inverse; eqs. 3.37-3.40) from the seed,
  re-seeded at random up to 5 times when it fails, as the test program of Appendix C does. It
  knows no joint limits (its answer is only wrapped by 2π into them) and no time budget.
* ``solve`` — the default solver, within a time budget (5 ms):

  1. KDL ``ChainIkSolverPos_LMA`` (Levenberg-Marquardt, which ignores joint limits) in runs of
     25 iterations, the first from the seed;
  2. a run that ends within 0.01 of the target (pose mode) is finished by KDL NR (≤ 10
     iterations, quadratic where LMA creeps); position / weighted modes use a numpy
     Levenberg-Marquardt on the target-frame error instead;
  3. a run that still makes progress (first run below 0.05, later runs ≥ 15 % better) is continued
     from where it stopped; one that stalls (a local minimum) is abandoned for a **random restart**
     from a uniformly random joint vector within the limits (TRAC-IK's KDL-RR idea);
  4. a converged answer has its revolute joints moved by multiples of 2π into the limits (the
     representative nearest the seed); one that cannot be brought inside counts as a failed try;
  5. by default the first such answer is returned (the first run starts at the seed, so it is
     usually the one nearest it); with ``prefer_closest=True`` the whole budget is used and the
     answer nearest the seed (Euclidean in joint space) of all those found is returned;
  6. the answer is checked again by forward kinematics (``model.fk``): ``success`` and every
     reported error come from that check, and ``q`` is never outside the joint limits (on a
     failure it is the best try that was inside).

* ``solve_kdl_nr_jl`` — TRAC-IK's "KDL" benchmark row (``ChainIkSolverPos_NR_JL``, one iteration
  per call, looped for 5 ms), only to calibrate this machine against TRAC-IK's published table.

The error and the success criterion (TRAC-IK's, ``KDL::diffRelative(target, actual)``):
the 6-vector e = (R_tᵀ (p − p_t), log(R_tᵀ R)) — the position error (m) and the rotation vector
(axis × angle, rad) of the remaining rotation, both along the *target* frame's axes. Success is
wᵢ·|eᵢ| ≤ tol for each of the six components, tol = 1e-5 by default, with weights w by mode:

* ``"pose"``: w = (1, 1, 1, 1, 1, 1) — the full 6-D pose within 1e-5 m and 1e-5 rad per axis;
* ``"position"``: w = (1, 1, 1, 0, 0, 0) — the tip position only (errors along base_link axes);
  the target's orientation, if any, is ignored. The default for an x y z target only: a target
  with an orientation is a full pose on every arm (as ``modbot ik``) unless ``mode="position"``
  is asked for — also for chains of fewer than 6 joints, which reach only some orientations;
* ``"weighted"``: w given by the caller (6 numbers, or 2: position, orientation; default
  (1, 1, 1, 0.01, 0.01, 0.01): orientation within tol/0.01 = 1e-3 rad). Equal rotation weights
  run on KDL's LMA (its L weights); unequal ones (e.g. (1, 1, 1, 1, 1, 0): rotation about the
  target's z free) need the numpy polish and take a few ms.

``position_error`` is |p − p_t| (m) and ``orientation_error`` the angle of R_tᵀR (rad; NaN only
when the target has no orientation), so a success can show a norm up to √3·tol. Every result of
a target with an orientation carries its orientation error, in position mode too (whose message
then says how far off the ignored orientation is). ``iterations``
counts local solver runs (LMA runs of ≤ 25 iterations, NR / LM polishes): KDL's Python
bindings do not expose the iteration counts inside a run.

>>> from modbot_kdl.model import RobotModel
>>> m = RobotModel.from_config("arm_6dof")
>>> r = solve(m, m.fk([0.1, -0.5, 0.8, 0.3, -1.2, 0.4]), rng=1)
>>> r.success, r.position_error < 1e-5, m.within_limits(r.q)
(True, True, True)
"""
import math
import time
from dataclasses import dataclass, field
from typing import Callable, Dict, List, Optional

import numpy as np
import PyKDL

from modbot_kdl.errors import ModelError
from modbot_kdl.model import per_model
from modbot_kdl.transforms import matrix_rotvec, matrix_rpy, rpy_matrix

TAU = 2.0 * math.pi
MODES = ("pose", "position", "weighted")
DEFAULT_WEIGHTS = (1.0, 1.0, 1.0, 0.01, 0.01, 0.01)
WEIGHTS = {"pose": (1.0,) * 6, "position": (1.0, 1.0, 1.0, 0.0, 0.0, 0.0)}

# Tuning of the default solver (measured on arm_4dof/5dof/6dof and the UR5, see bench/ik_bench.py):
LMA_CHUNK = 25            # KDL LMA iterations per run (KDL's LMA starts each run heavily damped)
LMA_MAX_CHUNKS = 12       # runs continued from the same start while they make progress:
LMA_NEAR = 0.05           #   the first run must end this close (weighted error) ...
LMA_PROGRESS = 0.85       #   ... and every further run cut the error by this factor at least
LMA_ROTATION_WEIGHT = 0.1  # LMA's internal weighting of rotation vs position in pose mode
LMA_SCALE = 16.0          # L's scale: KDL's LMA starts at damping 10 relative to (L·J)ᵀ(L·J), i.e. 10/scale²
LMA_EPS = 1e-11           # LMA's own stop (‖L·Δx‖), far below tol: the check is ours
LMA_EPS_JOINTS = 1e-8     # LMA's stop at a stationary point (gradient or step below this) ...
LMA_STATIONARY = (-100, -101)  # ... its codes E_GRADIENT_JOINTS_TOO_SMALL, E_INCREMENT_JOINTS_TOO_SMALL
NR_POLISH_BELOW = 0.01    # pose mode: a run ending this close is finished by KDL NR (quadratic) ...
NR_POLISH_ITER = 10       # ... of at most this many iterations
POSITION_POLISH_BELOW = 0.0  # position / isotropic weighted modes: LMA alone (no polish)
WEIGHTED_POLISH_BELOW = 3.0  # weighted mode, anisotropic weights: numpy LM after (almost) every run


@dataclass
class IKResult:
    """The answer of an IK solver. ``q`` is always within the joint limits (also on failure, then
    the best try); all errors are measured by ``model.fk(q)`` against the target."""
    success: bool
    q: Optional[np.ndarray]
    position_error: float          # |p(q) − p_target| (m)
    orientation_error: float       # rotation angle between R(q) and R_target (rad), NaN if none given
    iterations: int                # local solver runs (KDL LMA runs of ≤ 25 iterations / NR solves)
    restarts: int                  # random restarts (re-seeds) after the first start
    time: float                    # wall time of the call (s)
    message: str
    error: np.ndarray = field(default_factory=lambda: np.full(6, np.nan))   # e, target frame
    mode: str = "pose"
    solver: str = "default"


# --- poses and errors -------------------------------------------------------------------------

def pose_error(T, T_target):
    """e = (R_tᵀ(p − p_t), log(R_tᵀ R)): the 6-D error of pose T in the target frame (m, rad)."""
    A, B = T.tolist(), T_target.tolist()
    dp = [A[0][3] - B[0][3], A[1][3] - B[1][3], A[2][3] - B[2][3]]
    ep = [B[0][j] * dp[0] + B[1][j] * dp[1] + B[2][j] * dp[2] for j in range(3)]
    M = [[B[0][i] * A[0][j] + B[1][i] * A[1][j] + B[2][i] * A[2][j] for j in range(3)] for i in range(3)]
    return np.array(ep + matrix_rotvec(M))


def target_matrix(target):
    """(4x4 pose, has_orientation) of a target: a 4x4 pose, x y z (position only),
    x y z roll pitch yaw (m, rad) or a PyKDL.Frame. Anything else, NaN or a non-rotation: ModelError."""
    if isinstance(target, PyKDL.Frame):
        T = np.eye(4)
        for i in range(3):
            T[i, 3] = target.p[i]
            for j in range(3):
                T[i, j] = target.M[i, j]
        return T, True
    try:
        a = np.array(target, dtype=float)
    except (TypeError, ValueError):
        raise ModelError(f"IK target must be a 4x4 pose, x y z or x y z roll pitch yaw; got {target!r}") from None
    if a.shape not in ((3,), (6,), (4, 4)):
        raise ModelError(f"IK target must be a 4x4 pose, x y z or x y z roll pitch yaw; "
                         f"got an array of shape {a.shape}")
    if not math.isfinite(a.sum()):
        raise ModelError(f"IK target has non-finite values: {a.tolist()}")
    if a.shape == (3,):
        T = np.eye(4)
        T[:3, 3] = a
        return T, False
    if a.shape == (6,):
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = rpy_matrix(a[3:]), a[:3]
        return T, True
    R = a.tolist()
    gram = max(abs(R[0][i] * R[0][j] + R[1][i] * R[1][j] + R[2][i] * R[2][j] - (i == j))
               for i in range(3) for j in range(i, 3))
    det = (R[0][0] * (R[1][1] * R[2][2] - R[1][2] * R[2][1]) - R[0][1] * (R[1][0] * R[2][2] - R[1][2] * R[2][0])
           + R[0][2] * (R[1][0] * R[2][1] - R[1][1] * R[2][0]))
    if gram > 1e-6 or det < 0 or R[3] != [0.0, 0.0, 0.0, 1.0]:
        raise ModelError("IK target pose is not a rigid transform (its rotation part is not orthonormal "
                         "with det +1, or its last row is not 0 0 0 1)")
    return a, True


def _frame(T):
    return PyKDL.Frame(PyKDL.Rotation(*T[:3, :3].flatten().tolist()), PyKDL.Vector(*T[:3, 3].tolist()))


def _weights(mode, weights):
    if mode not in MODES:
        raise ModelError(f"IK mode must be one of {', '.join(MODES)}; got {mode!r}")
    if mode == "weighted":
        w = np.array(DEFAULT_WEIGHTS if weights is None else weights, dtype=float)
        if w.shape == (2,):
            w = np.repeat(w, 3)
        if w.shape != (6,) or not np.all(np.isfinite(w)) or np.any(w < 0) or not np.any(w[:3] > 0):
            raise ModelError(f"weights must be 6 (or 2: position, orientation) finite numbers ≥ 0 with a "
                             f"positive position weight; got {weights!r}")
    else:
        if weights is not None:
            raise ModelError(f"weights apply to mode='weighted' only (mode is {mode!r})")
        w = np.array(WEIGHTS[mode])
    return mode, w


def wrap_into_limits(q, lower, upper, reference=None, revolute=None):
    """Revolute joints moved by multiples of 2π into [lower, upper], nearest ``reference`` (0).

    Returns (q, inside). Prismatic joints (``revolute[i]`` False) are only checked.
    """
    q = np.array(q, dtype=float)
    ref = np.zeros_like(q) if reference is None else np.asarray(reference, dtype=float)
    inside = True
    for i, x in enumerate(q):
        lo, hi = lower[i] - 1e-12, upper[i] + 1e-12
        if revolute is not None and not revolute[i]:
            inside = inside and bool(lo <= x <= hi)
            continue
        if lo <= x <= hi and abs(x - ref[i]) <= math.pi:
            continue
        base = ref[i] + math.remainder(x - ref[i], TAU)
        best = None
        for k in (0, -1, 1, -2, 2, -3, 3):
            v = base + k * TAU
            if lo <= v <= hi and (best is None or abs(v - ref[i]) < abs(best - ref[i])):
                best = v
        if best is None:
            if not lo <= x <= hi:
                inside = False
        else:
            q[i] = min(max(best, lower[i]), upper[i])
    return q, inside


def nominal_seed(model):
    """The "nominal" joint vector of TRAC-IK's method: midway between the limits (0 if unbounded)."""
    lo, hi = np.asarray(model.lower, float), np.asarray(model.upper, float)
    mid = np.where(np.isfinite(lo) & np.isfinite(hi), 0.5 * (lo + hi), 0.0)
    return np.where(np.isfinite(lo) & ~np.isfinite(hi), lo, np.where(~np.isfinite(lo) & np.isfinite(hi), hi, mid))


def random_joints(model, rng):
    """A uniformly random joint vector within the limits (±π for unbounded revolute joints)."""
    lo, hi = _sampling_bounds(model)
    return rng.uniform(lo, hi)


def _sampling_bounds(model):
    lo = np.where(np.isfinite(model.lower), model.lower, -math.pi)
    hi = np.where(np.isfinite(model.upper), model.upper, math.pi)
    return lo, hi


def _rng(rng):
    return rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)


# --- the per-model KDL solvers ------------------------------------------------------------------

class _Kdl:
    """KDL solver objects of one model, made once (KDL solvers are not thread-safe: one per model)."""

    def __init__(self, model):
        self.model = model
        self.n = model.n
        self.chain = model.chain
        self.fk = PyKDL.ChainFkSolverPos_recursive(self.chain)
        self.revolute = [t in ("revolute", "continuous") for t in model.joint_types]
        self.lower, self.upper = np.asarray(model.lower, float), np.asarray(model.upper, float)
        self.sample_lo, self.sample_hi = _sampling_bounds(model)
        self.nominal = nominal_seed(model)
        self._lma = {}
        self._nr = {}

    def lma(self, L):
        key = tuple(float(x) for x in L)
        s = self._lma.get(key)
        if s is None:
            s = self._lma[key] = PyKDL.ChainIkSolverPos_LMA(self.chain, LMA_SCALE * np.array(key),
                                                            LMA_SCALE * LMA_EPS, LMA_CHUNK, LMA_EPS_JOINTS)
        return s

    def nr(self, maxiter, eps):
        key = (int(maxiter), float(eps))
        s = self._nr.get(key)
        if s is None:
            vel = PyKDL.ChainIkSolverVel_pinv(self.chain)
            s = self._nr[key] = (PyKDL.ChainIkSolverPos_NR(self.chain, self.fk, vel, key[0], key[1]), vel)
        return s[0]

    def nr_jl(self, eps):
        key = ("jl", float(eps))
        s = self._nr.get(key)
        if s is None:
            vel = PyKDL.ChainIkSolverVel_pinv(self.chain)
            lo, hi = self.jnt(np.maximum(self.lower, -1e300)), self.jnt(np.minimum(self.upper, 1e300))
            s = self._nr[key] = (PyKDL.ChainIkSolverPos_NR_JL(self.chain, lo, hi, self.fk, vel, 1, key[1]),
                                 vel, lo, hi)
        return s[0]

    def jnt(self, values):
        a = PyKDL.JntArray(self.n)
        for i, x in enumerate(values):
            a[i] = x
        return a

    def array(self, a):
        return np.array([a[i] for i in range(self.n)])


_kdl = per_model(_Kdl)


def _werr(f, target, Rt_inv, w):
    """max wᵢ|eᵢ| of KDL frame f against the KDL target (target-frame error), in C++ pieces."""
    dp = Rt_inv * (f.p - target.p)
    dr = (Rt_inv * f.M).GetRot()
    return max(w[0] * abs(dp[0]), w[1] * abs(dp[1]), w[2] * abs(dp[2]),
               w[3] * abs(dr[0]), w[4] * abs(dr[1]), w[5] * abs(dr[2]))


def _finish(model, q, T_target, has_orientation, w, tol, mode, solver, t0, iterations, restarts, message,
            clock=time.perf_counter):
    """The verified result of q: errors measured with model.fk, success by the 6-D criterion
    (in position mode the position error is along base_link's axes, as the solver minimised it)."""
    T = model.fk(q)
    e = pose_error(T, T_target)
    if mode == "position":
        e[:3] = T[:3, 3] - T_target[:3, 3]
    el = e.tolist()
    werr = float(max(wi * abs(x) for wi, x in zip(w, el)))
    ok = bool(werr <= tol)
    orientation = math.sqrt(el[3] ** 2 + el[4] ** 2 + el[5] ** 2) if has_orientation else float("nan")
    if not ok and message.startswith("solved"):
        message = f"FK check failed: weighted error {werr:.3g} > tol {tol:g}"
    elif ok and mode == "position" and has_orientation:
        message += f" (position only: the target's orientation is ignored, {orientation:.3g} rad off)"
    return IKResult(ok, q, math.sqrt(el[0] ** 2 + el[1] ** 2 + el[2] ** 2), orientation, iterations, restarts,
                    clock() - t0, message, e, mode, solver)


# --- the default solver -------------------------------------------------------------------------

def solve(model, target_pose, seed=None, timeout=0.005, tol=1e-5, mode=None, weights=None, rng=None,
          prefer_closest=False, clock=time.perf_counter):
    """Joint values that put the tip at ``target_pose`` (4x4, x y z, x y z r p y, or PyKDL.Frame).

    ``seed``: the start (default: ``nominal_seed``, midway between the limits). ``timeout`` (s)
    bounds the search; ``tol`` is the per-component criterion of the module docstring; ``mode``
    "pose" (the default for a target with an orientation, whatever the number of joints),
    "position" (the default for an x y z target; asked for, it ignores the target's orientation,
    and ``orientation_error`` still reports it) or "weighted" (``weights``: 6 numbers, or 2 =
    position, orientation). ``rng``: a numpy Generator or seed for the random restarts.

    By default the first verified solution is returned (the first run starts at the seed, so it is
    usually the one nearest it). With ``prefer_closest`` the whole budget is used and, of all
    solutions found, the one nearest the seed (Euclidean in joint space) is returned.

    ``clock``: the clock of the budget and of ``IKResult.time`` (default wall time,
    ``time.perf_counter``; ``time.process_time`` makes a benchmark immune to other processes).
    """
    t0 = clock()
    T_target, has_orientation = target_matrix(target_pose)
    if not has_orientation and mode in (None, "position"):
        mode = "position"
    elif not has_orientation:
        raise ModelError(f"mode {mode!r} needs a target orientation; x y z alone is a position target")
    mode, w = _weights(mode or "pose", weights)
    if not (tol > 0 and math.isfinite(tol)) or not (timeout >= 0 and math.isfinite(timeout)):
        raise ModelError(f"tol must be > 0 and timeout ≥ 0 (finite); got tol={tol!r}, timeout={timeout!r}")
    kdl = _kdl(model)
    seed = kdl.nominal if seed is None else model.check(seed, "seed")
    T_eff = T_target
    if mode == "position":                       # orientation ignored: errors along base_link axes
        T_eff = T_target.copy()
        T_eff[:3, :3] = np.eye(3)
    target = _frame(T_eff)
    Rt_inv = target.M.Inverse()
    if mode == "pose":
        L = (1.0, 1.0, 1.0) + (LMA_ROTATION_WEIGHT,) * 3
    elif mode == "position":
        L = (1.0, 1.0, 1.0, 0.0, 0.0, 0.0)
    else:       # LMA weighs base_link axes: the smallest rotation weight; numpy LM does the rest
        L = (float(np.mean(w[:3])),) * 3 + (float(np.min(w[3:])),) * 3
    lma = kdl.lma(L)
    nr = kdl.nr(NR_POLISH_ITER, tol * 1e-3) if mode == "pose" else None
    anisotropic = mode == "weighted" and (np.ptp(w[:3]) > 0 or np.ptp(w[3:]) > 0)
    polish_below = (WEIGHTED_POLISH_BELOW if anisotropic else
                    NR_POLISH_BELOW if nr is not None else POSITION_POLISH_BELOW)
    wl = w.tolist()
    deadline = t0 + timeout
    f, out, polished = PyKDL.Frame(), PyKDL.JntArray(kdl.n), PyKDL.JntArray(kdl.n)
    start = kdl.jnt(seed)
    calls = restarts = chunks = 0
    prev = math.inf
    found: List[np.ndarray] = []
    best_raw, best_err = None, math.inf
    wrapped_out = 0
    seeds: List[List[float]] = []
    while True:
        rc = lma.CartToJnt(start, target, out)
        calls += 1
        chunks += 1
        kdl.fk.JntToCart(out, f)
        err = _werr(f, target, Rt_inv, wl)
        stalled = rc in LMA_STATIONARY and not anisotropic   # a local minimum of LMA's error
        if tol * 1e-3 < err < polish_below and not stalled:   # finish by Newton (LMA creeps here)
            if nr is not None:
                nr.CartToJnt(out, target, polished)
                kdl.fk.JntToCart(polished, f)
                err_nr = _werr(f, target, Rt_inv, wl)
                if err_nr < err:
                    err, out, polished = err_nr, polished, out
            else:
                q_pol, err_pol = _polish(model, kdl.array(out), T_eff, w, tol)
                if err_pol < err:
                    err, out = err_pol, kdl.jnt(q_pol)
            calls += 1
        if err <= tol:
            q, inside = wrap_into_limits(kdl.array(out), kdl.lower, kdl.upper, seed, kdl.revolute)
            if inside:
                found.append(q)
                if not prefer_closest:
                    break
            else:
                wrapped_out += 1
        elif err < best_err:                      # kept raw; wrapped only if it is the answer
            best_raw, best_err = kdl.array(out), err
        if clock() >= deadline:
            break
        if err > tol and not stalled and chunks < LMA_MAX_CHUNKS and (err < LMA_NEAR if chunks == 1 else err < LMA_PROGRESS * prev):
            prev = err                            # still converging: continue from where it got
            start, out = out, start
            continue
        if not seeds:                             # random restarts drawn 16 at a time (cheaper)
            if not isinstance(rng, np.random.Generator):   # made only when needed: it costs 40 µs
                rng = _rng(rng)
            seeds = rng.uniform(kdl.sample_lo, kdl.sample_hi, (16, kdl.n)).tolist()
        restarts += 1                             # stalled (or, with prefer_closest, solved): jump
        start = kdl.jnt(seeds.pop())
        chunks, prev = 0, math.inf
    if found:
        q = min(found, key=lambda x: float(np.linalg.norm(x - seed)))
        msg = f"solved ({len(found)} solution{'s' if len(found) > 1 else ''} found, nearest the seed)" \
            if prefer_closest else "solved"
        res = _finish(model, q, T_target, has_orientation, w, tol, mode, "default", t0, calls, restarts, msg, clock)
        if res.success or not prefer_closest:
            return res
    if best_raw is not None:                      # the best try, brought (or clipped) into the limits
        best_q = np.clip(wrap_into_limits(best_raw, kdl.lower, kdl.upper, seed, kdl.revolute)[0],
                         kdl.lower, kdl.upper)
    else:
        best_q = np.clip(seed, kdl.lower, kdl.upper)
    why = (f"no solution within {timeout * 1e3:g} ms ({calls} solver runs, {restarts} random restarts)"
           + (f"; {wrapped_out} solutions outside the joint limits" if wrapped_out else "")
           + f"; best weighted error {min(best_err, 1e300):.3g} (tol {tol:g})")
    if mode == "pose" and model.n < 6:
        why += f"; a {model.n}-joint arm reaches only some orientations: try mode='position'"
    return _finish(model, best_q, T_target, has_orientation, w, tol, mode, "default", t0, calls, restarts, why,
                   clock)


def _error_jacobian(model, q, T, T_target):
    """d e / d q of the target-frame error e = (R_tᵀ(p − p_t), log(R_tᵀR)) (6 x n)."""
    J = model.jacobian(q)
    Rt = T_target[:3, :3]
    phi = _rotvec_np(Rt.T @ T[:3, :3])
    th = float(np.linalg.norm(phi))
    K = np.array([[0, -phi[2], phi[1]], [phi[2], 0, -phi[0]], [-phi[1], phi[0], 0]])
    if th < 1e-6:
        Jr_inv = np.eye(3) + 0.5 * K + K @ K / 12.0
    else:                                     # inverse right Jacobian of SO(3)
        Jr_inv = np.eye(3) + 0.5 * K + (1 / th ** 2 - (1 + math.cos(th)) / (2 * th * math.sin(th))) * K @ K
    return np.vstack([Rt.T @ J[:3], Jr_inv @ T[:3, :3].T @ J[3:]])


def _rotvec_np(R):
    return np.array(matrix_rotvec(R.tolist()))


def _polish(model, q, T_target, w, tol, iters=15):
    """Levenberg-Marquardt on the weighted target-frame error, in numpy (position and weighted
    modes; with the exact Jacobian of the rotation vector). Returns (best q, its weighted error)."""
    T = model.fk(q)
    e = pose_error(T, T_target)
    err, cost = float(np.max(w * np.abs(e))), float(np.sum((w * e) ** 2))
    lam = 1e-4
    for _ in range(iters):
        if err <= tol * 1e-3:
            break
        Jw = _error_jacobian(model, q, T, T_target) * w[:, None]
        g, H = Jw.T @ (w * e), Jw.T @ Jw
        while True:
            q_new = q - np.linalg.solve(H + lam * (np.diag(np.diag(H)) + 1e-9 * np.eye(len(q))), g)
            T_new = model.fk(q_new)
            e_new = pose_error(T_new, T_target)
            cost_new = float(np.sum((w * e_new) ** 2))
            if cost_new < cost:
                q, T, e, cost = q_new, T_new, e_new, cost_new
                err, lam = float(np.max(w * np.abs(e))), max(lam / 10, 1e-9)
                break
            lam *= 10
            if lam > 1e6:
                return q, err
    return q, err


# --- the thesis' baseline -----------------------------------------------------------------------

def solve_kdl_nr(model, target_pose, seed=None, rng=None, max_reseeds=5, eps=1e-5, maxiter=100, tol=1e-5,
                 clock=time.perf_counter):
    """The thesis' solver (§3.3.2, Appendix C): KDL NR + pinv, up to ``max_reseeds`` random re-seeds.

    Starts at ``seed`` (default: the nominal pose), runs ``ChainIkSolverPos_NR(maxiter, eps)``, and
    while it fails re-seeds with a random joint vector within the limits. A full 6-D pose target
    only (NR stops on all six twist components). The answer is wrapped into the joint limits
    (representation only) and checked by FK with the same criterion as ``solve`` (``tol``), so
    ``success`` means the same for both solvers.
    """
    t0 = clock()
    T_target, has_orientation = target_matrix(target_pose)
    if not has_orientation:
        raise ModelError("the KDL NR baseline solves full poses only (x y z r p y or 4x4); "
                         "use the default solver for a position target")
    kdl = _kdl(model)
    seed = nominal_seed(model) if seed is None else model.check(seed, "seed")
    w = np.ones(6)
    target = _frame(T_target)
    Rt_inv = target.M.Inverse()
    nr = kdl.nr(maxiter, eps)
    out, f = PyKDL.JntArray(kdl.n), PyKDL.Frame()
    start = kdl.jnt(seed)
    best_q, best_err, restarts, why = None, math.inf, 0, ""
    for attempt in range(max_reseeds + 1):
        if attempt:
            restarts += 1
            rng = _rng(rng)
            start = kdl.jnt(rng.uniform(kdl.sample_lo, kdl.sample_hi))
        rc = nr.CartToJnt(start, target, out)
        kdl.fk.JntToCart(out, f)
        err = _werr(f, target, Rt_inv, (1.0,) * 6)
        q_raw = kdl.array(out)
        if not np.all(np.isfinite(q_raw)):
            continue
        q, inside = wrap_into_limits(q_raw, kdl.lower, kdl.upper, seed, kdl.revolute)
        if rc >= 0 and err <= tol and inside:
            return _finish(model, q, T_target, True, w, tol, "pose", "kdl_nr", t0, attempt + 1, restarts, "solved",
                           clock)
        why = (f"KDL NR: {nr.strError(rc)}" if rc < 0 else
               "converged outside the joint limits" if not inside else f"converged to error {err:.3g} > tol {tol:g}")
        if inside and err < best_err:
            best_q, best_err = q, err
    if best_q is None:
        best_q = np.clip(seed, kdl.lower, kdl.upper)
    return _finish(model, best_q, T_target, True, w, tol, "pose", "kdl_nr", t0, max_reseeds + 1, restarts,
                   f"no solution after {max_reseeds + 1} starts (last: {why})", clock)


def solve_kdl_nr_jl(model, target_pose, seed=None, timeout=0.005, eps=1e-5, tol=1e-5, clock=time.perf_counter):
    """TRAC-IK's "KDL" benchmark row, for calibration: ``ChainIkSolverPos_NR_JL`` with one iteration
    per call, called again from its last result until it converges or ``timeout`` (s) passes
    (trac_ik_lib test/ik_tests.cpp). It clamps to the joint limits and never restarts."""
    t0 = clock()
    T_target, has_orientation = target_matrix(target_pose)
    if not has_orientation:
        raise ModelError("the KDL NR_JL solver solves full poses only (x y z r p y or 4x4)")
    kdl = _kdl(model)
    seed = kdl.nominal if seed is None else model.check(seed, "seed")
    solver = kdl.nr_jl(eps)
    target = _frame(T_target)
    q, result = kdl.jnt(seed), PyKDL.JntArray(kdl.n)
    deadline = t0 + timeout
    calls = 0
    while True:
        rc = solver.CartToJnt(q, target, result)
        calls += 1
        q, result = result, q
        if rc >= 0 or clock() >= deadline:
            break
    q_out = np.clip(kdl.array(q), kdl.lower, kdl.upper)
    msg = "solved" if rc >= 0 else f"no solution within {timeout * 1e3:g} ms ({calls} NR_JL iterations)"
    return _finish(model, q_out, T_target, True, np.ones(6), tol, "pose", "kdl_nr_jl", t0, calls, 0, msg, clock)


SOLVERS: Dict[str, Callable] = {"kdl_nr": solve_kdl_nr, "default": solve, "kdl_nr_jl": solve_kdl_nr_jl}
SOLVER_TITLES = {"kdl_nr": "KDL NR + 5 re-seeds (thesis)", "default": "default (LMA + restarts)",
                 "kdl_nr_jl": "KDL NR_JL in a 5 ms loop (TRAC-IK's KDL row)"}


# --- the benchmark of Table 7.1 -----------------------------------------------------------------

# Thesis Table 7.1 (KDL NR through MoveIt, 1000 targets, seeds random; times of whole requests).
# AEE..AYE as printed (the thesis labels them m and rad; by eqs. 7.3-7.6 they are mean squares).
THESIS_TABLE_7_1 = {
    4: {"success": 0.99, "time": 0.03, "AEE": 2.37e-7, "ARE": 8.69e-7, "APE": 8.69e-7, "AYE": 9.20e-7},
    5: {"success": 1.00, "time": 81.21e-3, "AEE": 1.23e-6, "ARE": 1.97e-6, "APE": 3.96e-7, "AYE": 2.06e-6},
    6: {"success": 0.88, "time": 4.20, "AEE": 2.07e-6, "ARE": 5.54e-7, "APE": 5.59e-8, "AYE": 5.67e-7},
}
# TRAC-IK README v1.5.1, UR5 row (10,000 targets, 5 ms, 1e-5, nominal seed; C++), and the same
# conditions measured on this machine from PyKDL (shared/reference/perf_anchors.md §1).
TRACIK_UR5 = {"KDL": {"success": 0.1652, "time": 4.21e-3}, "KDL-RR": {"success": 0.8858, "time": 0.74e-3},
              "TRAC-IK": {"success": 0.9917, "time": 0.37e-3}}
PYKDL_UR5_MEASURED = {"NR_JL": {"success": 0.350, "time": 0.59e-3},
                      "NR_JL + random restarts": {"success": 0.912, "time": 1.78e-3}}


def _angle_diff(a, b):
    return math.remainder(a - b, TAU)


def benchmark(model, n=1000, seed=0, solvers=("kdl_nr", "default"), mode="pose", timeout=0.005, tol=1e-5,
              seed_q="nominal", progress: Optional[Callable[[str, int, int], None]] = None, name=None,
              clock=time.perf_counter):
    """Table 7.1 for ``model``: every solver on the same ``n`` targets, FK of uniformly random q.

    Targets and seeds follow TRAC-IK's method: q uniform within the limits, target = FK(q) (so it
    is reachable, also as a full pose for 4 and 5 joints), seed = the nominal pose (``seed_q``
    "nominal") or a random joint vector per target ("random", as Appendix C). ``mode``: "pose"
    (the 6-D pose within tol per component, as Table 7.1 and TRAC-IK) or "position" (for the
    default solver only). Success is judged here again, by ``model.fk`` of the returned q, the
    criterion of ``solve``, and the limits; a claimed success that fails this check counts as
    a failure (``false_claims``).

    Per solver (eqs. 7.1-7.6): ``success_rate`` (solved / n), ``mean_time`` (s, over all n calls,
    failures included, timed from Python around the call), and AEE, ARE, APE, AYE: the *mean of
    squared* errors (eq. 7.3 is a mean squared error despite its name: m², rad²) over the solved
    targets — |d − p|² of the position and the roll, pitch, yaw differences (URDF RPY, wrapped to
    ±π) — plus median/p99/max time, mean restarts and limit violations. ``clock``: wall time
    (default) or ``time.process_time`` (CPU time of this process: budgets and times that other
    processes on a shared machine cannot steal; the same figures on an idle machine).
    """
    if mode not in ("pose", "position"):
        raise ModelError(f"benchmark mode must be pose or position; got {mode!r}")
    if seed_q not in ("nominal", "random"):
        raise ModelError(f"seed_q must be 'nominal' or 'random'; got {seed_q!r}")
    if n < 1:
        raise ModelError(f"n must be at least 1; got {n}")
    unknown = [s for s in solvers if s not in SOLVERS]
    if unknown:
        raise ModelError(f"unknown solver {', '.join(unknown)}; known: {', '.join(SOLVERS)}")
    if mode == "position" and set(solvers) & {"kdl_nr", "kdl_nr_jl"}:
        raise ModelError("the KDL NR solvers solve full poses only: use mode='pose' or solvers=('default',)")
    rng = np.random.default_rng(seed)
    qs = [random_joints(model, rng) for _ in range(n)]
    targets = [model.fk(q) for q in qs]
    nominal = nominal_seed(model)
    seeds = [random_joints(model, rng) if seed_q == "random" else nominal for _ in range(n)]
    w = np.array(WEIGHTS[mode])
    out = {"robot": name, "base_link": model.base_link, "tip_link": model.tip_link, "dof": model.n, "n": n,
           "seed": seed,
           "mode": mode, "timeout": timeout, "tol": tol, "seed_q": seed_q,
           "clock": "cpu" if clock is time.process_time else "wall", "solvers": {}}
    for k, name in enumerate(solvers):
        fn = SOLVERS[name]
        solver_rng = np.random.default_rng([seed, k + 1])
        times, restarts, sq = [], [], []
        solved = false_claims = violations = 0
        for i, (T, s) in enumerate(zip(targets, seeds)):
            target = T if mode == "pose" else T[:3, 3]
            t0 = clock()
            if name == "kdl_nr":
                r = fn(model, target, seed=s, rng=solver_rng, tol=tol, clock=clock)
            elif name == "kdl_nr_jl":
                r = fn(model, target, seed=s, timeout=timeout, tol=tol, clock=clock)
            else:
                r = fn(model, target, seed=s, timeout=timeout, tol=tol, mode=mode, rng=solver_rng, clock=clock)
            times.append(clock() - t0)
            restarts.append(r.restarts)
            Tq = model.fk(r.q)
            e = pose_error(Tq, T if mode == "pose" else _position_frame(T))
            inside = model.within_limits(r.q)
            violations += not inside
            ok = bool(np.max(w * np.abs(e)) <= tol) and inside
            false_claims += r.success and not ok
            if ok:
                solved += 1
                d_rpy, p_rpy = matrix_rpy(T[:3, :3]), matrix_rpy(Tq[:3, :3])
                angles = [_angle_diff(a, b) ** 2 for a, b in zip(d_rpy, p_rpy)] if mode == "pose" else [math.nan] * 3
                sq.append([float(np.sum((T[:3, 3] - Tq[:3, 3]) ** 2))] + angles)
            if progress is not None:
                progress(name, i + 1, n)
        times = np.array(times)
        sq = np.array(sq) if sq else np.full((1, 4), np.nan)
        out["solvers"][name] = {
            "title": SOLVER_TITLES[name], "success_rate": solved / n, "solved": solved,
            "mean_time": float(times.mean()), "median_time": float(np.median(times)),
            "p99_time": float(np.percentile(times, 99)), "max_time": float(times.max()),
            "AEE": float(np.mean(sq[:, 0])), "ARE": float(np.mean(sq[:, 1])),
            "APE": float(np.mean(sq[:, 2])), "AYE": float(np.mean(sq[:, 3])),
            "max_position_error": float(np.sqrt(np.max(sq[:, 0]))),
            "mean_restarts": float(np.mean(restarts)), "limit_violations": violations,
            "false_claims": false_claims}
    return out


def _position_frame(T):
    P = np.eye(4)
    P[:3, 3] = T[:3, 3]
    return P
