#!/usr/bin/env bash
# `make demo`: the best real thing modbot does end to end so far. Until the pick-and-place demo on
# the whole node graph exists, that is: build the 3-DOF arm of thesis Fig. 3.1 from its modules,
# print its DH table as read back from the URDF, solve the analytic IK of §3.3.1, and run the
# thesis' test trajectory in simulation with the velocity and the computed torque controllers.
set -euo pipefail
cd "$(dirname "$0")/.."
echo "modbot demo (for now: the 3-DOF arm described, its kinematics, and its controllers in simulation;"
echo "             the pick-and-place demo on the whole node graph comes later)"
mkdir -p build/demo
modbot describe thesis_3dof -o build/demo/thesis_3dof.urdf
check_urdf build/demo/thesis_3dof.urdf | head -n 2
modbot dh thesis_3dof
modbot ik thesis_3dof 0.2 0.1 0.4 --all
python bench/tracking_bench.py --out build/demo
