"""Where does the demo's pick and place part when the grasp starts later? (issue 18)

    python bench/grasp_shift_bench.py [--delays 0 0.1 0.23 0.46] [--offset 0.0005 -0.0003] [--top-above-tcp MM]

SimHW, the computed torque controller and the gripper controller of the shipped controllers.yaml in
one process (no ROS, no load dependence): the arm at Pick, the object fed into the nest at A, and
after 3 s the cycle from GRIP CLOSE on (close; lift to AbovePick; carry to AbovePlace and Place;
0.5 s; open; back to AbovePlace), each run with the close sent ``delay`` s later, as a loaded
machine delivers it. The motions are single segments (1.5 s, 2 s for the carry) started on the
controller's grid, not the planner's. Prints, per run and phase, how far the object is from where
it was in the first run at the same time after the close, and how far the gripper's set-point is
(degrees), and where run 1 placed the object relative to the cell's place point. ``--top-above-tcp``
tries the cell with the object standing that high (demo_cell.TOP_ABOVE_TCP, set before the cell is
built). Everything after the close is the same physics shifted in time, so any difference grows
from the state the close met (the settling arm and object, nanometres apart).
Needs the workspace sourced (``source devel/setup.bash``).
"""
import argparse
import math
import os
import time

import numpy as np
import yaml

from modbot_bringup import demo_cell
from modbot_bringup.demo_cell import BOX, JOINTS, Cell
from modbot_control.controller import ControllerContext
from modbot_control.controllers.gripper_servo import DEFAULT_THRESHOLD_NM
from modbot_control.controllers.trajectory import TrajectoryGoal
from modbot_control.manager import ControllerManager
from modbot_control.sim_hw import SimHW, build_urdf, load_config
from modbot_kdl.model import RobotModel
from modbot_kdl.trajectory import TrajectoryPoint

CONTROLLERS = os.path.join(os.path.dirname(__file__), "..", "src", "modbot_control", "config",
                           "thesis_3dof_controllers.yaml")
ARM, GRIPPER = "computed_torque_controller", "gripper_controller"
SETTLE = 3.0                # s from the feed to the close (the demo's feed and approach take about that)
DT = 0.001
# (phase, what starts it, s it lasts): the arm's point, or the gripper's servo target in degrees
PHASES = (("closed", ("grip", 180.0), 1.5), ("lifted", ("AbovePick", 1.5), 2.5),
          ("carried", ("AbovePlace", 2.0), 2.5), ("at Place", ("Place", 1.5), 2.0),
          ("released", ("grip", 0.0), 1.0), ("placed", ("AbovePlace", 1.5), 2.0))


def cycle(cell, delay, offset):
    """[(phase, object position, gripper set-point deg)] of one cycle whose close is ``delay`` s late."""
    hw = SimHW.from_config("thesis_3dof")
    try:
        hw.reset_joints(dict(zip(JOINTS, cell.points["Pick"])))
        for s in cell.fixtures + [cell.fed_box(np.array(offset))]:
            hw.spawn(s.name, "box", list(s.size), (tuple(s.centre), tuple(s.orientation)), s.mass, s.friction)
        with open(CONTROLLERS) as f:
            params = yaml.safe_load(f)
        cm = ControllerManager(hw, params.get, ControllerContext(robot_description=build_urdf(load_config("thesis_3dof"))))
        for name in (ARM, GRIPPER):
            cm.load(name)
        cm.switch([ARM, GRIPPER], [], start_asap=True)
        arm, gripper = cm.controllers[ARM].controller, cm.controllers[GRIPPER].controller
        steps = 0

        def run_until(t_end):
            nonlocal steps
            while steps * DT < t_end - 1e-9:
                cm.cycle(steps * DT, DT)
                hw.advance(DT)
                steps += 1

        run_until(SETTLE + delay)
        out, seq = [], 0
        for phase, (what, arg), lasts in PHASES:
            now = steps * DT
            if what == "grip":
                seq += 1
                gripper.command(math.radians(arg), DEFAULT_THRESHOLD_NM, seq=seq)
            else:
                arm.submit(TrajectoryGoal(list(JOINTS), [TrajectoryPoint(arg, list(cell.points[what]))]), now)
            run_until(now + lasts)
            out.append((phase, np.array(hw.get_pose("box")[0]), gripper.servo.setpoint))
        return out
    finally:
        hw.close()


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--delays", type=float, nargs="+", default=[0.0, 0.1, 0.23, 0.46],
                    help="s the close comes later in each run (default: 0 0.1 0.23 0.46)")
    ap.add_argument("--offset", type=float, nargs=2, default=[0.0005, -0.0003], metavar=("DX", "DY"),
                    help="the feed error, m (default: 0.0005 -0.0003)")
    ap.add_argument("--top-above-tcp", type=float, metavar="MM",
                    help=f"the object's top above the tcp, mm (default: the cell's {demo_cell.TOP_ABOVE_TCP * 1e3:g})")
    args = ap.parse_args()
    if any(not (math.isfinite(d) and d >= 0) for d in args.delays):
        ap.error(f"delays must be seconds ≥ 0, got {args.delays}")
    if args.top_above_tcp is not None:
        if not math.isfinite(args.top_above_tcp):
            ap.error(f"--top-above-tcp must be a number of mm, got {args.top_above_tcp}")
        demo_cell.TOP_ABOVE_TCP = args.top_above_tcp * 1e-3
    cell = Cell(RobotModel.from_config("thesis_3dof", tip_link="tcp"))
    cpu = time.process_time()
    runs = [cycle(cell, d, args.offset) for d in args.delays]
    print(f"uptime load {', '.join(f'{x:.2f}' for x in os.getloadavg())}; CPU {time.process_time() - cpu:.1f} s; "
          f"feed error {args.offset} m; TOP_ABOVE_TCP {demo_cell.TOP_ABOVE_TCP * 1e3:g} mm of the {BOX[2] * 1e3:g} mm box; "
          f"run 1 placed it {np.round((runs[0][-1][1] - cell.place) * 1e3, 3).tolist()} mm from the place point")
    for delay, run in zip(args.delays[1:], runs[1:]):
        parts = [f"{phase} {np.linalg.norm(p - p0) * 1e6:.3f} um / {abs(s - s0):.1e} deg"
                 for (phase, p, s), (_, p0, s0) in zip(run, runs[0])]
        print(f"close {delay:g} s later than run 1: " + ", ".join(parts))


if __name__ == "__main__":
    main()
