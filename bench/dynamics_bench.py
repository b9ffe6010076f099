"""Cost of one kinematics / dynamics call from Python against KDL's own call (issue 18 goal: rnea,
gravity and fk ≤ 1.5× KDL's call on pre-filled arrays, in the same run).

    python bench/dynamics_bench.py [CONFIG] [-n CALLS]

Each RobotModel call (numpy in, numpy out, argument checks included; the compiled
``modbot_kdl._kdl``) is timed twice: on a new state every call (cycling through 64 random
states, so no input is reused) and on one state (the same q again, as in a control cycle that
calls rnea and gravity on one measured q). The floor is the bare PyKDL solver call on pre-filled
JntArrays; the ratios are RobotModel's time over it. Times are this process's CPU time, best of
5 repeats (the floor and the two calls timed in turn in each), with the ``uptime`` load printed
(the machine is shared).
"""
import argparse
import os
import platform
import time

import numpy as np
import PyKDL

from modbot_kdl.model import RobotModel

STATES = 64


def per_call(fns, n):
    """µs of CPU time per call of each fn(k), k = 0 … n-1: best of 5 repeats, the functions timed
    in turn within each repeat so that a change of load hits all of them alike."""
    best = [float("inf")] * len(fns)
    for _ in range(5):
        for i, fn in enumerate(fns):
            t = time.process_time()
            for k in range(n):
                fn(k)
            best[i] = min(best[i], (time.process_time() - t) / n)
    return [b * 1e6 for b in best]


def jnt(values):
    a = PyKDL.JntArray(len(values))
    for i, x in enumerate(values):
        a[i] = x
    return a


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("config", nargs="?", default="arm_6dof")
    ap.add_argument("-n", type=int, default=20000, help="calls per repeat")
    args = ap.parse_args()
    m = RobotModel.from_config(args.config)
    rng = np.random.default_rng(0)
    Q, QD, QDD = (rng.uniform(-1, 1, (STATES, m.n)) for _ in range(3))
    jq, jqd, jqdd, tau = jnt(Q[0]), jnt(QD[0]), jnt(QDD[0]), PyKDL.JntArray(m.n)
    g = PyKDL.Vector(*m.gravity_vector)
    rne, dyn, fk = PyKDL.ChainIdSolver_RNE(m.chain, g), PyKDL.ChainDynParam(m.chain, g), \
        PyKDL.ChainFkSolverPos_recursive(m.chain)
    wrenches = [PyKDL.Wrench() for _ in range(m.chain.getNrOfSegments())]
    frame = PyKDL.Frame()
    s = STATES - 1
    print(f"dynamics bench: {args.config} ({m.n} joints), {platform.processor() or platform.machine()}, "
          f"Python {platform.python_version()}, CPU time, best of 5 x {args.n} calls, "
          f"load {', '.join(f'{x:.2f}' for x in os.getloadavg())}")
    rows = [
        ("rnea", lambda k: rne.CartToJnt(jq, jqd, jqdd, wrenches, tau),
         lambda k: m.rnea(Q[k & s], QD[k & s], QDD[k & s]), lambda k: m.rnea(Q[0], QD[0], QDD[0])),
        ("gravity", lambda k: dyn.JntToGravity(jq, tau), lambda k: m.gravity(Q[k & s]), lambda k: m.gravity(Q[0])),
        ("fk", lambda k: fk.JntToCart(jq, frame), lambda k: m.fk(Q[k & s]), lambda k: m.fk(Q[0])),
        ("mass_matrix", None, lambda k: m.mass_matrix(Q[k & s]), None),
        ("jacobian", None, lambda k: m.jacobian(Q[k & s]), None),
    ]
    print(f"  {'call':<12} {'KDL floor':>10} {'new state':>10} {'ratio':>6} {'same state':>11} {'ratio':>6}  (us/call)")
    for name, floor, new, same in rows:
        times = iter(per_call([fn for fn in (floor, new, same) if fn], args.n))
        f, a, b = (next(times) if fn else None for fn in (floor, new, same))
        cells = [f"{f:10.2f}" if f else f"{'':10}", f"{a:10.2f}", f"{a / f:6.2f}" if f else f"{'':6}",
                 f"{b:11.2f}" if b else f"{'':11}", f"{b / f:6.2f}" if f and b else ""]
        print(f"  {name:<12} " + " ".join(cells))


if __name__ == "__main__":
    main()
