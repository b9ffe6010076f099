#!/usr/bin/env bash
# `make demo`: the best real thing modbot does end to end so far. Until the pick-and-place demo
# on the full node graph exists, that is: build the 3-DOF arm of thesis Fig. 3.1 from its modules,
# print its modified DH table as read back from the URDF, and its tool0 pose at q = 0.
set -euo pipefail
cd "$(dirname "$0")/.."
echo "modbot demo (for now: describe the thesis' 3-DOF robot; the pick-and-place demo comes later)"
mkdir -p build/demo
modbot describe thesis_3dof -o build/demo/thesis_3dof.urdf
check_urdf build/demo/thesis_3dof.urdf | head -n 2
modbot dh thesis_3dof
