"""Is the simulated demo cell time-invariant, and is the fed object ever at rest? (issue 18)

    python bench/sim_shift_bench.py [--shift-ms 7] [--seconds 4]

SimHW alone (no ROS, no load dependence): the demo cell's fixtures, the arm at Home, and the
object fed into the nest at A twice, the second time ``--shift-ms`` later. Prints, every 0.25 s
after the feed, how far the object moved since the last line (its creep) and how far apart the
two feeds are at the same time after the feed (0 if a delay only shifts the physics in time).
Needs the workspace sourced (``source devel/setup.bash``).
"""
import argparse
import os

import numpy as np

from modbot_bringup.demo_cell import JOINTS, Cell
from modbot_control.sim_hw import SimHW
from modbot_kdl.model import RobotModel

REPORT_EVERY = 250          # physics steps (0.25 s)


def feed(cell, shift_steps, steps, offset=(0.0005, -0.0003)):
    """The object's positions every REPORT_EVERY steps after a feed made ``shift_steps`` late."""
    hw = SimHW.from_config("thesis_3dof")
    try:
        hw.reset_joints(dict(zip(JOINTS, cell.points["Home"])))
        for s in cell.fixtures:
            hw.spawn(s.name, "box", list(s.size), (tuple(s.centre), tuple(s.orientation)), s.mass, s.friction)
        for _ in range(shift_steps):
            hw.step()
        box = cell.fed_box(np.array(offset))
        hw.spawn(box.name, "box", list(box.size), (tuple(box.centre), tuple(box.orientation)), box.mass, box.friction)
        out = []
        for k in range(steps):
            hw.step()
            if (k + 1) % REPORT_EVERY == 0:
                out.append(np.array(hw.get_pose(box.name)[0]))
        return np.array(out)
    finally:
        hw.close()


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--shift-ms", type=int, default=7)
    ap.add_argument("--seconds", type=float, default=4.0)
    args = ap.parse_args()
    cell = Cell(RobotModel.from_config("thesis_3dof", tip_link="tcp"))
    steps = round(args.seconds * 1000)
    a, b = feed(cell, 0, steps), feed(cell, args.shift_ms, steps)
    print(f"uptime load {', '.join(f'{x:.2f}' for x in os.getloadavg())}; feed {args.shift_ms} ms later in run 2")
    for k in range(len(a)):
        moved = np.linalg.norm(a[k] - a[k - 1]) * 1e9 if k else float("nan")
        print(f"{(k + 1) * REPORT_EVERY / 1000:5.2f} s after the feed: moved {moved:6.1f} nm since the last line, "
              f"runs apart {np.linalg.norm(a[k] - b[k]) * 1e9:.3f} nm")


if __name__ == "__main__":
    main()
