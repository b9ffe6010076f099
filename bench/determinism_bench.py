"""Is the simulated cell deterministic? ``modbot demo`` twice with the same seed, once as the machine
is and once under a load this bench makes itself (``--load`` busy processes), and the placed
positions compared cycle by cycle (goal: within 0.01 mm; the demo's goals met in both runs).

    python bench/determinism_bench.py [--cycles 5] [--seed 3] [--load 20] [--output DIR]

Prints, per run, the ``uptime`` load averages before and after, the wall time, the CPU time the
demo's processes used, and the demo's goals; then, per cycle, where the two runs part: the object's
position at the grasp's and at the release's gripper result (the demo's report records it), and
how much later (simulated time) the loaded run started its actions after the previous one ended. The busy processes are this bench's own children
(a ``while True: pass`` each), stopped by PID when the loaded run ends.
Needs the workspace sourced (``source devel/setup.bash``).
"""
import argparse
import json
import os
import resource
import subprocess
import sys
import time

import numpy as np


def load_average():
    return ", ".join(f"{x:.2f}" for x in os.getloadavg())


def run_demo(cycles, seed, output):
    """One ``modbot demo`` into output: (report.json's dict, exit status, wall s, CPU s of its processes)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.monotonic()
    with open(os.path.join(output + ".log"), "w") as log:
        rc = subprocess.call(["modbot", "demo", "--cycles", str(cycles), "--seed", str(seed), "--output", output],
                             stdout=log, stderr=subprocess.STDOUT)
    wall = time.monotonic() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    path = os.path.join(output, "report.json")
    report = json.load(open(path)) if os.path.exists(path) else None
    return report, rc, wall, cpu


def describe(label, report, rc, wall, cpu, loads):
    print(f"{label}: exit {rc}, {wall:.0f} s wall, {cpu:.0f} s CPU (demo and its nodes), "
          f"uptime load before {loads[0]}, after {loads[1]}")
    if report is None:
        print("  no report.json")
        return
    s = report["summary"]
    print(f"  {s['completed']} of {s['cycles']} cycles, cycle time mean {s['cycle_time']['mean']:.3f} s (simulated)")
    for goal, (value, limit, met) in s["goals"].items():
        print(f"  {'met' if met else 'MISSED':6} {goal}: {value:.6g} (limit {limit:g})")


def where_they_part(reports):
    """Per cycle: |Δ| of the box at the close and at the release result (µm), and the range of
    (loaded − as is) delays between an action's end and the next one's start (ms, simulated)."""
    for k, (a, b) in enumerate(zip(*(r["cycles"] for r in reports))):
        boxes = []
        for command in ("close", "open"):
            pa, pb = ([g["box"] for g in c["grips"] if g["command"] == command and "box" in g][-1:] for c in (a, b))
            boxes.append(f"{np.linalg.norm(np.subtract(pa[0], pb[0])) * 1e6:.2f}" if pa and pb else "-")

        def gaps(c):
            actions = sorted(c["grips"] + c["motions"], key=lambda x: x["sent"] or 0.0)
            return [n["sent"] - p["done"] for p, n in zip(actions, actions[1:]) if n["sent"] and p["done"]]
        ga, gb = gaps(a), gaps(b)
        d = (np.array(gb) - np.array(ga)) * 1e3 if len(ga) == len(gb) and ga else None
        later = f"{d.min():+.0f} to {d.max():+.0f} ms" if d is not None else "-"
        print(f"  cycle {k + 1}: box at the grasp {boxes[0]} µm apart, at the release {boxes[1]} µm; "
              f"loaded starts after the previous action's end {later} vs as is")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cycles", type=int, default=5)
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--load", type=int, default=20, help="busy processes during the second run")
    ap.add_argument("--output", default="build/bench/determinism")
    args = ap.parse_args()
    os.makedirs(args.output, exist_ok=True)
    runs = {}
    for label, busy in (("as is", 0), (f"loaded (+{args.load} busy processes)", args.load)):
        hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(busy)]
        try:
            if hogs:
                time.sleep(10.0)                  # let the load average see them
            loads = [load_average()]
            result = run_demo(args.cycles, args.seed, os.path.join(args.output, "loaded" if busy else "idle"))
            loads.append(load_average())
        finally:
            for p in hogs:
                p.kill()
                p.wait()
        describe(label, *result, loads)
        runs[label] = result[0]
    reports = list(runs.values())
    if any(r is None for r in reports):
        print("determinism: not compared (a run wrote no report)")
        return 1
    placed = [np.array([c["placed"] for c in r["cycles"]]) for r in reports]
    n = min(len(p) for p in placed)
    if n == 0:
        print("determinism: not compared (no cycle completed)")
        return 1
    d = np.linalg.norm(placed[0][:n] - placed[1][:n], axis=1) * 1e3
    print(f"placed positions, as is vs loaded, over {n} cycles: max difference {d.max():.6f} mm "
          f"(per cycle {', '.join(f'{x:.6f}' for x in d)}; goal <= 0.01 mm: {'met' if d.max() <= 0.01 else 'MISSED'})")
    where_they_part(reports)
    goals = all(met for r in reports for _, _, met in r["summary"]["goals"].values())
    return 0 if d.max() <= 0.01 and goals and len(placed[0]) == len(placed[1]) else 1


if __name__ == "__main__":
    sys.exit(main())
