"""Cost of one inverse-dynamics call from Python (issue goal: ≤ 10 µs for 6 joints).

Measures, in the same run on the same state, RobotModel.rnea (numpy in, numpy out, argument
checks included) against the bare KDL ChainIdSolver_RNE call on pre-filled JntArrays (the floor
set by KDL itself), plus the other dynamics terms.
"""
import argparse
import platform
import time

import numpy as np
import PyKDL

from modbot_kdl.model import RobotModel


def per_call(fn, n):
    best = float("inf")
    for _ in range(5):                       # best of 5 repeats: the machine is shared and noisy
        t = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t) / n)
    return best * 1e6


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("config", nargs="?", default="arm_6dof")
    ap.add_argument("-n", type=int, default=20000, help="calls per repeat")
    args = ap.parse_args()
    m = RobotModel.from_config(args.config)
    rng = np.random.default_rng(0)
    q, qd, qdd = (rng.uniform(-1, 1, m.n) for _ in range(3))
    jq, jqd, jqdd, tau = (PyKDL.JntArray(m.n) for _ in range(4))
    for arr, v in ((jq, q), (jqd, qd), (jqdd, qdd)):
        for i, x in enumerate(v):
            arr[i] = x
    solver = PyKDL.ChainIdSolver_RNE(m.chain, PyKDL.Vector(0, 0, -9.81))
    wrenches = [PyKDL.Wrench() for _ in range(m.chain.getNrOfSegments())]
    print(f"dynamics bench: {args.config} ({m.n} joints), {platform.processor() or platform.machine()}, "
          f"Python {platform.python_version()}, best of 5 x {args.n} calls")
    rows = [("KDL ChainIdSolver_RNE, pre-filled arrays (floor)", lambda: solver.CartToJnt(jq, jqd, jqdd, wrenches, tau)),
            ("RobotModel.rnea(q, qd, qdd)  [goal <= 10 us]", lambda: m.rnea(q, qd, qdd)),
            ("RobotModel.gravity(q)", lambda: m.gravity(q)),
            ("RobotModel.mass_matrix(q)", lambda: m.mass_matrix(q)),
            ("RobotModel.fk(q)", lambda: m.fk(q)),
            ("RobotModel.jacobian(q)", lambda: m.jacobian(q))]
    for label, fn in rows:
        print(f"  {label:<52} {per_call(fn, args.n):7.2f} us/call")


if __name__ == "__main__":
    main()
