"""The planner node on the live simulated graph: plan around a box, execute, end at the goal; and
what it refuses (issue 16), on the same graph."""
import json
import math
import os
import subprocess
import sys
import time

import pytest
import rosgraph

from graph_tools import REPO, free_port, stop
from store_tools import damaged_store

CONTROLLERS = os.path.join(REPO, "src", "modbot_control", "config", "thesis_3dof_controllers.yaml")
CLIENT = os.path.join(os.path.dirname(__file__), "planner_client.py")
HARDENING = os.path.join(os.path.dirname(__file__), "planner_hardening_client.py")


class Graph:
    """A private rosmaster, the controller manager on SimHW (computed torque), the planner whose
    point store (``~points_db``) is damaged."""

    def __init__(self, tmp):
        self.log_path = tmp / "graph.log"
        self.log = open(self.log_path, "w")
        port = free_port()
        self.env = dict(os.environ, ROS_MASTER_URI=f"http://127.0.0.1:{port}", ROS_HOSTNAME="127.0.0.1",
                        ROS_LOG_DIR=str(tmp / "log"), ROS_HOME=str(tmp / "ros_home"))
        self.env.pop("ROS_IP", None)
        self.db = str(tmp / "points.db")
        damaged_store(self.db)
        self.procs = [subprocess.Popen(["rosmaster", "--core", "-p", str(port)], env=self.env, stdout=self.log,
                                       stderr=self.log)]
        master = rosgraph.Master("/planner_test", master_uri=self.env["ROS_MASTER_URI"])
        deadline = time.monotonic() + 20
        while True:
            try:
                master.getPid()
                break
            except Exception:
                if time.monotonic() > deadline:
                    raise RuntimeError("rosmaster did not start") from None
                time.sleep(0.05)
        master.setParam("/use_sim_time", True)
        for argv in (["rosrun", "modbot_control", "controller_manager", "_hardware:=sim", "_config:=thesis_3dof",
                      f"_controllers:={CONTROLLERS}"],
                     ["rosrun", "modbot_control", "spawner", "joint_state_controller", "computed_torque_controller",
                      "--no-unload", "--timeout", "300"],
                     ["rosrun", "modbot_planner", "planner", "_controller:=computed_torque_controller",
                      "_acm_samples:=2000", f"_points_db:={self.db}"]):
            self.procs.append(subprocess.Popen(argv, env=self.env, stdout=self.log, stderr=self.log))

    def client(self, path):
        r = subprocess.run([sys.executable, path], env=self.env, capture_output=True, text=True, timeout=240)
        assert r.returncode == 0, r.stdout + r.stderr + self.log_path.read_text()[-3000:]
        return json.loads(r.stdout.strip().splitlines()[-1])

    def close(self):
        for p in reversed(self.procs):
            stop(p)
        self.log.close()


@pytest.fixture(scope="module")
def graph(tmp_path_factory):
    g = Graph(tmp_path_factory.mktemp("planner_graph"))
    try:
        yield g
    finally:
        g.close()


def test_ptp_plans_around_a_box_and_reaches_the_goal(graph):
    out = graph.client(CLIENT)
    assert out["spawned"] and out["success"], out["message"]
    assert out["planned_around"] is True                 # the straight joint-1 sweep hits the box
    assert out["final"] == pytest.approx(out["goal"], abs=math.radians(0.5))
    assert out["box_moved"] < 1e-3                       # not touched (a touch knocks it off its pedestal)


@pytest.fixture(scope="module")
def hardening(graph):
    return graph.client(HARDENING)


def test_scalings_and_budgets_out_of_range_are_refused_with_the_range(hardening):
    for label, r in hardening["scalings"].items():
        name = label.split()[0] + "_scaling"
        assert r["success"] is False and f"{name} must be in [0.01, 1]" in r["message"], (label, r)
    assert hardening["plan budget 1e9"]["success"] is False
    assert "time_budget must be in (0, 60] s" in hardening["plan budget 1e9"]["message"]


def test_a_bogus_lin_goal_type_is_success_false_with_the_allowed_types(hardening):
    r = hardening["lin bogus"]
    assert r["success"] is False and r["message"] == "unknown goal type 'bogus'; allowed: joint, pose, named", r


def test_a_named_goal_from_a_damaged_store_answers_with_the_store_error(hardening, graph):
    r = hardening["named, damaged store"]
    assert r["success"] is False and r["message"].startswith(f"{graph.db}: "), r
    assert "PRAGMA integrity_check" in r["message"] and "backup" in r["message"], r


def test_scene_objects_in_an_unknown_frame_or_absurdly_large_are_refused(hardening):
    assert hardening["add in map"]["success"] is False
    assert "are in base_link (frame_id 'base_link' or empty), not 'map'" in hardening["add in map"]["message"]
    assert hardening["add 1e300 box"]["success"] is False
    assert "at most 100" in hardening["add 1e300 box"]["message"]
    assert hardening["add wall"]["success"] is True
    assert "in_map" not in hardening["scene"] and "huge" not in hardening["scene"] and "wall" in hardening["scene"]


def test_execute_refuses_a_trajectory_through_a_scene_object_and_the_arm_stays(hardening):
    r = hardening["execute through the wall"]
    assert r["success"] is False and "the trajectory collides at t = " in r["message"] and "wall" in r["message"], r
    assert hardening["after refusal"] == pytest.approx(hardening["start"], abs=1e-3)


def test_execute_takes_one_point_with_the_joints_in_another_order(hardening):
    r = hardening["execute reordered"]
    assert r["success"] is True and r["message"] == "executed", r
    assert hardening["final"] == pytest.approx(hardening["goal"], abs=math.radians(0.5))


def test_execute_takes_a_trajectory_the_planner_planned(hardening):
    r = hardening["execute a plan"]
    assert r["success"] is True and r["message"] == "executed", r
    assert hardening["back"] == pytest.approx(hardening["start"], abs=math.radians(0.5))
