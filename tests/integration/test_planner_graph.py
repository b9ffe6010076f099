"""The planner node on the live simulated graph: plan around a box, execute, end at the goal."""
import json
import math
import os
import subprocess
import sys

import pytest

from graph_tools import REPO, stop

CONTROLLERS = os.path.join(REPO, "src", "modbot_control", "config", "thesis_3dof_controllers.yaml")
CLIENT = os.path.join(os.path.dirname(__file__), "planner_client.py")


def test_ptp_plans_around_a_box_and_reaches_the_goal(ros_master, tmp_path):
    env = ros_master
    subprocess.run(["rosparam", "set", "/use_sim_time", "true"], env=env, check=True)
    log = open(tmp_path / "graph.log", "w")
    procs = [subprocess.Popen(argv, env=env, stdout=log, stderr=log) for argv in (
        ["rosrun", "modbot_control", "controller_manager", "_hardware:=sim", "_config:=thesis_3dof",
         f"_controllers:={CONTROLLERS}"],
        ["rosrun", "modbot_control", "spawner", "joint_state_controller", "computed_torque_controller", "--no-unload"],
        ["rosrun", "modbot_planner", "planner", "_controller:=computed_torque_controller", "_acm_samples:=2000"])]
    try:
        r = subprocess.run([sys.executable, CLIENT], env=env, capture_output=True, text=True, timeout=240)
        assert r.returncode == 0, r.stdout + r.stderr + (tmp_path / "graph.log").read_text()[-3000:]
        out = json.loads(r.stdout.strip().splitlines()[-1])
    finally:
        for p in reversed(procs):
            stop(p)
        log.close()
    assert out["spawned"] and out["success"], out["message"]
    assert out["planned_around"] is True                 # the straight joint-1 sweep hits the box
    assert out["final"] == pytest.approx(out["goal"], abs=math.radians(0.5))
    assert out["box_moved"] < 1e-3                       # not touched (a touch knocks it off its pedestal)
