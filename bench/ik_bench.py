"""Thesis Table 7.1 for the KDL NR baseline and the default IK solver, in the same run.

    python bench/ik_bench.py [CONFIG|path.urdf ...] [-n N] [--seed S] [--ur5] [--json]

Default: arm_4dof, arm_5dof, arm_6dof with 1000 full-pose targets each; ``--ur5`` (or passing
bench/robots/ur5.urdf) adds the UR5 with 10,000 targets next to TRAC-IK's published UR5 row,
plus TRAC-IK's own "KDL" row (NR_JL in a 5 ms loop) measured here to calibrate the machine.
Budgets and times are wall time; on a shared, busy machine add ``--cpu-time`` (CPU time of this
process), which other processes cannot steal. The same code runs as ``modbot ik-bench``; the
core is ``modbot_kdl.ik.benchmark``.
Needs the workspace sourced (``source devel/setup.bash``).
"""
import sys

from modbot_bringup.commands_ik import bench_main

if __name__ == "__main__":
    sys.exit(bench_main(sys.argv[1:]))
