"""Joint-space path planning with OMPL (thesis §5.4.1-5.4.2: RRT* from the current state to the goal).

OMPL 2 Python bindings (PyPI ``ompl``): a ``RealVectorStateSpace`` over the joint limits, the
``CollisionChecker`` as a plain Python validity checker, and the path-length objective. Motions
are checked by ``motion_valid`` when the caller gives one (``Planner`` does: states ≤ 5 mm of
robot motion apart keeping the padding plus half that spacing, in one batched call,
collision.py), else by OMPL's discrete motion
validator at ``resolution`` × the space's maximum extent (MoveIt's
``longest_valid_segment_fraction``, 0.005 as the Setup Assistant writes it).

* ``RRTConnect`` is the default (MoveIt's default pipeline: RRTConnect, then simplification),
  with a range of ``DEFAULT_RANGE`` = 0.5 rad. Issue 19 measured it on the narrow-passage scene
  (bench/planning_bench.py): two trees, each extended towards the other, find the slot in tens
  of milliseconds, where RRT* with OMPL's automatic range (0.2 × the maximum extent: 6.2 rad on
  six ±2π joints, so that almost every edge crosses an obstacle) solved 20 % in 5 s; short edges
  are what lets a tree creep through a passage. The simplifier then shortens the path.
* ``RRTstar`` (the thesis' choice) by name, with OMPL's and MoveIt's settings: goal bias 0.05,
  range 0 = automatic, rewire factor 1.1, delayed collision checking. Others by name:
  ``PLANNERS``. PRM and PRMstar are left out: their roadmap thread calls the termination
  condition while the planner holds Python's lock, and they deadlock with a Python collision
  checker in these bindings (the benchmark's reference runs PRMstar under OMPL's own timed
  termination condition, which does not call Python).
* **Stopping**: a planner that does not optimise stops at its first solution (``stop`` =
  "solved"). An optimising one (RRT*, Informed RRT*, BIT*) stops when its cost has *converged* —
  less than ``convergence_gain`` (1 %) shorter than ``convergence_window`` (0.5 s) earlier
  ("converged") — or when ``time_budget`` is spent ("budget"). No solution within the budget is a
  ``PlanningError``.
* **Attempts**: a planner that does not optimise (RRTConnect) searches again, from scratch, up
  to ``attempts`` (4) times while within ``improve_time`` (1 s) of the start, unless its path is
  the straight line (nothing is shorter); every solution is simplified and the shortest returned (MoveIt's ``num_planning_attempts``; the benchmark
  measures what it buys against a 60 s RRT* / PRM* reference).
* **Simplification** (for every planner, as MoveIt does): OMPL's ``PathSimplifier.simplify``
  (shortcutting, vertex reduction, B-spline smoothing; at most ``simplify_time``). Not
  ``ropeShortcutPath``: in ompl 2.0.1 it leaves invalid vertices (seen on a box-obstacle query).
  Lengths are joint-space (rad, Euclidean) before and after.

The caller checks start and goal first (to name a colliding pair); ``plan_path`` only searches.
"""
import math
import time
from dataclasses import dataclass
from typing import List

import numpy as np
import ompl.base as ob
import ompl.geometric as og
import ompl.util as ou

from modbot_planner.errors import PlanningError

ou.setLogLevel(ou.LOG_ERROR)

DEFAULT_PLANNER = "RRTConnect"
DEFAULT_RESOLUTION = 0.005        # longest valid segment, fraction of the maximum extent
CONVERGENCE_GAIN = 0.01           # converged: less than 1 % gain ...
CONVERGENCE_WINDOW = 0.5          # ... over the last 0.5 s
PLANNERS = {                      # name -> (OMPL class, optimising)
    "RRTstar": (og.RRTstar, True),
    "InformedRRTstar": (og.InformedRRTstar, True),
    "BITstar": (og.BITstar, True),
    "RRTConnect": (og.RRTConnect, False),
    "RRT": (og.RRT, False),
    "KPIECE1": (og.KPIECE1, False),
    "BKPIECE1": (og.BKPIECE1, False),
    "LBKPIECE1": (og.LBKPIECE1, False),
}
ATTEMPTS = 4                      # RRTConnect solutions, each simplified, the shortest returned ...
IMPROVE_TIME = 1.0                # ... while within 1 s of the start (MoveIt: num_planning_attempts)
BATCHED = {"RRTConnect", "RRT"}   # motion_valid for these (they call only checkMotion(s1, s2)); RRT*'s
#                                   many rewiring checks stay at OMPL's coarser discrete resolution
DEFAULT_RANGE = 0.5               # rad: RRTConnect's and RRT's longest tree edge (module docstring)
UNAVAILABLE = {"PRM", "PRMstar", "LazyPRM", "LazyPRMstar"}


@dataclass
class PathPlan:
    """A collision-free joint-space path and how it was found."""
    waypoints: List[np.ndarray]       # after simplification, start first, goal last
    planner: str
    stop: str                         # "converged" | "budget" | "solved"
    time_to_first_solution: float     # s
    planning_time: float              # s, the search
    simplification_time: float        # s
    first_length: float               # rad: the first solution
    planned_length: float             # rad: when the search stopped (after RRT*'s optimisation)
    length: float                     # rad: after simplification
    checks: int                       # validity checks during search and simplification
    resolution: float


def resolve_planner(name):
    """The canonical planner name (case-insensitive, MoveIt's 'kConfigDefault' suffix allowed)."""
    key = str(name).replace("kConfigDefault", "").replace("geometric::", "").lower()
    for known in PLANNERS:
        if known.lower() == key:
            return known
    if key in {u.lower() for u in UNAVAILABLE}:
        raise PlanningError(f"planner '{name}' is not available: OMPL's PRM family deadlocks with a Python "
                            f"collision checker in the ompl 2 bindings; use one of {', '.join(PLANNERS)}")
    raise PlanningError(f"unknown planner '{name}'; known planners: {', '.join(PLANNERS)}")


def path_length(waypoints):
    return float(sum(np.linalg.norm(np.asarray(b) - np.asarray(a)) for a, b in zip(waypoints, waypoints[1:])))


class _MotionValidator(ob.MotionValidator):
    """OMPL's motion checks through ``motion_valid(q_a, q_b) -> bool`` (one batched call per motion)."""

    def __init__(self, si, motion_valid, n):
        super().__init__(si)
        self._motion_valid, self._idx = motion_valid, range(n)

    def checkMotion(self, s1, s2):
        return bool(self._motion_valid(np.array([s1[i] for i in self._idx]), np.array([s2[i] for i in self._idx])))


class Space:
    """OMPL's ``SpaceInformation`` over the joint limits (``si``) with ``is_valid`` as its state
    validity checker (counting ``checks``) and ``motion_valid`` as its motion validator if given."""

    def __init__(self, is_valid, lower, upper, resolution=DEFAULT_RESOLUTION, motion_valid=None):
        n = len(lower)
        space = ob.RealVectorStateSpace(n)
        bounds = ob.RealVectorBounds(n)
        for i in range(n):
            bounds.setLow(i, float(lower[i]))
            bounds.setHigh(i, float(upper[i]))
        space.setBounds(bounds)
        space.setLongestValidSegmentFraction(resolution)
        self.si = ob.SpaceInformation(space)
        self.checks = 0
        idx = range(n)

        def valid(state):
            self.checks += 1
            return is_valid([state[i] for i in idx])

        self.si.setStateValidityChecker(valid)
        self._validator = None if motion_valid is None else _MotionValidator(self.si, motion_valid, n)
        if self._validator is not None:      # (referenced here as long as the space lives)
            self.si.setMotionValidator(self._validator)
        self.si.setup()

    def state(self, q):
        x = self.si.allocState()
        for i, v in enumerate(q):
            x[i] = float(v)
        return x


def plan_path(is_valid, start, goal, lower, upper, planner=DEFAULT_PLANNER, time_budget=5.0,
              resolution=DEFAULT_RESOLUTION, goal_bias=0.05, range_=None, rewire_factor=1.1,
              convergence_gain=CONVERGENCE_GAIN, convergence_window=CONVERGENCE_WINDOW, simplify_time=1.0,
              clock=time.perf_counter, motion_valid=None, attempts=ATTEMPTS, improve_time=IMPROVE_TIME):
    """Search a path start → goal (joint vectors) with ``is_valid(q) -> bool``; returns a PathPlan.

    ``motion_valid(q_a, q_b) -> bool``: checks a straight motion (q_b included, q_a not) in one
    call, for the planners in ``BATCHED`` and the simplifier; without it OMPL's discrete motion
    validator checks states ``resolution`` × the maximum extent apart. ``range_``: the longest
    tree edge (rad; None: ``DEFAULT_RANGE`` for RRTConnect and RRT, OMPL's automatic 0.2 × the
    maximum extent for the others; 0: automatic).
    ``attempts``: a planner that does not optimise searches up to this many times (within
    ``improve_time`` s of the start, and the budget), each path simplified; the shortest is kept.
    ``clock``: the time base of budget, convergence and the reported times (wall time; a
    benchmark on a busy machine may pass ``time.process_time``)."""
    name = resolve_planner(planner)
    if not (time_budget > 0 and math.isfinite(time_budget)):
        raise PlanningError(f"time budget must be a positive number of seconds, got {time_budget!r}")
    if not (0 < resolution <= 1):
        raise PlanningError(f"resolution (longest valid segment fraction) must be in (0, 1], got {resolution!r}")
    n = len(start)
    space = Space(is_valid, lower, upper, resolution, motion_valid if name in BATCHED else None)
    si = space.si
    s, g = space.state(start), space.state(goal)
    pdef = ob.ProblemDefinition(si)
    pdef.setStartAndGoalStates(s, g)
    objective = ob.PathLengthOptimizationObjective(si)
    cls, optimising = PLANNERS[name]
    if not optimising:
        objective.setCostThreshold(ob.Cost(math.inf))      # any path satisfies: stop at the first
    pdef.setOptimizationObjective(objective)
    p = cls(si)
    if range_ is None:
        range_ = DEFAULT_RANGE if name in ("RRTConnect", "RRT") else 0.0
    if name in ("RRTstar", "InformedRRTstar"):
        p.setGoalBias(goal_bias)
        p.setRange(range_)
        p.setRewireFactor(rewire_factor)
        p.setDelayCC(True)
    elif name == "BITstar":
        p.setRewireFactor(rewire_factor)
    elif hasattr(p, "setRange"):
        p.setRange(range_)
        if hasattr(p, "setGoalBias"):
            p.setGoalBias(goal_bias)
    p.setProblemDefinition(pdef)
    p.setup()

    t0 = clock()
    deadline = t0 + time_budget
    history = []              # (time, cost) whenever the best cost changed
    state = {"stop": "budget"}
    best_cost = getattr(p, "bestCost", None) if optimising else None

    def terminate():
        now = clock()
        if best_cost is not None:
            c = best_cost().value()
            if math.isfinite(c):
                if not history or c < history[-1][1]:
                    history.append((now, c))
                if now - history[0][0] >= convergence_window:
                    before = history[0][1]
                    for t_h, c_h in history:          # the cost convergence_window ago
                        if t_h > now - convergence_window:
                            break
                        before = c_h
                    if before - c < convergence_gain * before:
                        state["stop"] = "converged"
                        return True
        return now >= deadline

    status = p.solve(ob.PlannerTerminationCondition(terminate))
    t_search = clock() - t0
    if not pdef.hasExactSolution() or status.getStatus() != ob.PlannerStatus.EXACT_SOLUTION:
        raise PlanningError(f"time budget exceeded: {name} found no path in {time_budget:g} s "
                            f"({space.checks} states checked)")
    path = pdef.getSolutionPath()
    if not optimising:
        state["stop"] = "solved"
        t_first = t_search
    else:
        t_first = history[0][0] - t0 if history else t_search
    planned = _waypoints(path, n)
    first_length = history[0][1] if history else path_length(planned)
    t1 = clock()
    simplify_deadline = t1 + simplify_time
    simplifier = og.PathSimplifier(si)
    simplifier.simplify(path, ob.PlannerTerminationCondition(lambda: clock() >= simplify_deadline))
    waypoints = _waypoints(path, n)
    improve_deadline = min(deadline, t0 + improve_time)
    more = attempts - 1 if not optimising and len(waypoints) > 2 else 0    # 2 waypoints: the straight line
    for _ in range(more):                                       # more first solutions, the shortest kept
        if clock() >= improve_deadline:
            break
        p.clear()
        pdef.clearSolutionPaths()
        p.solve(ob.PlannerTerminationCondition(lambda: clock() >= improve_deadline))
        if not pdef.hasExactSolution():
            break
        path = pdef.getSolutionPath()
        simplify_deadline = clock() + simplify_time
        simplifier.simplify(path, ob.PlannerTerminationCondition(lambda: clock() >= simplify_deadline))
        other = _waypoints(path, n)
        if path_length(other) < path_length(waypoints):
            waypoints = other
    waypoints[0], waypoints[-1] = np.array(start, float), np.array(goal, float)
    return PathPlan(waypoints, name, state["stop"], t_first, t_search, clock() - t1,
                    first_length, path_length(planned), path_length(waypoints), space.checks, resolution)


def _waypoints(path, n):
    return [np.array([path.getState(k)[i] for i in range(n)]) for k in range(path.getStateCount())]
