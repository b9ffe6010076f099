"""The operator panel against the live simulated graph (issue 8's panel tests).

One graph for the module: a private rosmaster, the controller manager on SimHW with the computed
torque controller, the planner. The robot is thesis_3dof with joint 1's upper limit at 3° (so a
jog can run into a limit near the home pose). Each test runs the real panel (Qt offscreen) in
``panel_live_client.py`` (rospy allows one node per process), which presses its buttons with
QTest and prints what it saw as JSON.
"""
import json
import math
import os
import subprocess
import sys
import time

import pytest
import rosgraph

from graph_tools import REPO, free_port, stop

HERE = os.path.dirname(os.path.abspath(__file__))
CLIENT = os.path.join(HERE, "panel_live_client.py")
CONTROLLERS = os.path.join(REPO, "src", "modbot_control", "config", "thesis_3dof_controllers.yaml")
J1_UPPER_DEG = 3.0
CONFIG = f"""name: thesis_3dof_panel_test
base: {{mount: top}}
modules:
  - {{type: active, twist_deg: -90}}
  - {{type: active, twist_deg: 180}}
  - {{type: active, twist_deg: 180}}
  - {{type: gripper}}
joint_limits:
  joint1: {{lower_deg: -170, upper_deg: {J1_UPPER_DEG}}}
"""
CONTROLLER = "computed_torque_controller"


class Graph:
    def __init__(self, tmp):
        self.tmp = tmp
        self.db = str(tmp / "points.db")
        port = free_port()
        self.env = dict(os.environ, ROS_MASTER_URI=f"http://127.0.0.1:{port}", ROS_HOSTNAME="127.0.0.1",
                        ROS_LOG_DIR=str(tmp / "log"), ROS_HOME=str(tmp / "ros_home"), QT_QPA_PLATFORM="offscreen")
        self.env.pop("ROS_IP", None)
        self.log_path = tmp / "graph.log"
        self.log = open(self.log_path, "w")
        self.procs = [subprocess.Popen(["rosmaster", "--core", "-p", str(port)], env=self.env, stdout=self.log,
                                       stderr=self.log)]
        self.master = rosgraph.Master("/panel_test", master_uri=self.env["ROS_MASTER_URI"])
        self._wait(lambda: self.master.getPid(), 20, "rosmaster")
        self.master.setParam("/use_sim_time", True)
        config = tmp / "robot.yaml"
        config.write_text(CONFIG)
        for argv in (["rosrun", "modbot_control", "controller_manager", "_hardware:=sim", f"_config:={config}",
                      f"_controllers:={CONTROLLERS}"],
                     ["rosrun", "modbot_control", "spawner", "joint_state_controller", CONTROLLER, "--no-unload", "--timeout", "300"],
                     ["rosrun", "modbot_planner", "planner", f"_controller:={CONTROLLER}", "_acm_samples:=2000",
                      f"_points_db:={self.db}"]):
            self.procs.append(subprocess.Popen(argv, env=self.env, stdout=self.log, stderr=self.log))
        self._wait(lambda: self.master.lookupService("/planner/ptp"), 90, "the planner")

    def _wait(self, probe, timeout, what):
        deadline = time.monotonic() + timeout
        while True:
            try:
                if probe():
                    return
            except Exception:
                pass
            if time.monotonic() > deadline or any(p.poll() is not None for p in self.procs):
                raise RuntimeError(f"{what} did not come up:\n{self.log_path.read_text()[-3000:]}")
            time.sleep(0.1)

    def client(self, scenario, **args):
        p = subprocess.Popen([sys.executable, CLIENT, scenario, self.db, json.dumps(args)], env=self.env,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            out, err = p.communicate(timeout=120)
        except subprocess.TimeoutExpired:
            stop(p)
            out, err = p.communicate()
        lines = out.strip().splitlines()
        assert p.returncode == 0 and lines, (f"{scenario}: exit {p.returncode}\n{out[-2000:]}\n{err[-3000:]}\n"
                                             f"{self.log_path.read_text()[-2000:]}")
        return json.loads(lines[-1])

    def close(self):
        for p in reversed(self.procs):
            stop(p, 3.0)
        self.log.close()


@pytest.fixture(scope="module")
def graph(tmp_path_factory):
    g = Graph(tmp_path_factory.mktemp("panel_live"))
    try:
        yield g
    finally:
        g.close()


def delta(out):
    return [a - b for a, b in zip(out["after"], out["before"])]


def test_plus_on_joint_2_moves_joint_2_by_one_step_and_no_other_joint(graph):
    out = graph.client("jog", start=[-20.0, 10.0, 30.0], step=5.0)
    d = delta(out)
    assert out["goals"] == 1, out                               # one PTP was executed
    assert d[1] == pytest.approx(5.0, abs=0.2), out             # joint 2: one step of 5°
    # the others keep their set-points (the start), and the arm rests within the computed torque
    # loop's ±0.19° friction band of them (docs/panel.md)
    assert out["after"][0] == pytest.approx(-20.0, abs=0.2) and out["after"][2] == pytest.approx(30.0, abs=0.2), out
    assert out["reference_after"][0] == pytest.approx(-20.0, abs=1e-6), out
    assert out["reference_after"][2] == pytest.approx(30.0, abs=1e-6), out
    assert out["reference_after"][1] == pytest.approx(15.0, abs=1e-6)   # the set-point moved by exactly 5°
    assert out["message"].startswith("jog joint2 +: 1 step of 5°"), out


def test_clicks_on_joint_1_never_change_the_set_points_of_joints_2_and_3(graph):
    """Issue 15: each hold used to re-command where a joint *was* (inside the controller's steady-state
    error), so three clicks of joint 1 "+" ratcheted joint 3's set-point."""
    out = graph.client("clicks", start=[-30.0, 20.0, -40.0], joint="joint1", step=2.0, clicks=3)
    assert out["set_after"][0] == pytest.approx(out["set_before"][0] + 3 * 2.0, abs=1e-6), out
    assert out["set_after"][1:] == pytest.approx(out["set_before"][1:], abs=1e-9), out


def test_holding_a_jog_button_repeats_the_step_and_the_release_halts(graph):
    out = graph.client("hold", start=[0.0, 0.0, 0.0], step=2.0, speed=20.0, hold=1.5)
    d = delta(out)
    assert out["goals"] >= 3, out                                # repeated while held
    assert d[0] < -3 * 2.0 + 0.5, out                            # joint 1 went down several steps
    assert abs(out["after"][0] - out["at_release"][0]) < 1.0, out   # halted at the release, not a step later
    assert out["after"][1:] == pytest.approx([0.0, 0.0], abs=0.2), out     # set-points kept (friction band)
    assert "halted" in out["message"], out


def test_a_cartesian_jog_moves_the_tip_along_a_base_axis(graph):
    out = graph.client("cartesian", start=[-20.0, 40.0, 50.0], axis="z", sign=-1, step_mm=10.0)
    d = [a - b for a, b in zip(out["tip_after"], out["tip_before"])]
    d_set = [a - b for a, b in zip(out["set_after"], out["set_before"])]
    assert out["goals"] == 1, out
    assert d_set == pytest.approx([0.0, 0.0, -0.010], abs=1e-4), out      # the set-point: exactly 10 mm down
    assert d == pytest.approx([0.0, 0.0, -0.010], abs=2e-3), out          # the arm, within its friction band
    assert out["rotation_enabled"] is False                               # 3 joints: position only
    assert out["message"].startswith("jog z −: 1 step of 10 mm"), out


def test_a_jog_into_a_limit_or_a_collision_is_refused_and_the_arm_does_not_move(graph):
    out = graph.client("refuse", limit_step=5.0, fold_start=[-20.0, 10.0, 125.0], fold_step=10.0,
                       box_start=[-30.0, 10.0, 30.0], box_below=0.05, box_step=5.0)
    for case, reason in (("limit", "outside the joint limits: joint1"), ("self", "in collision: module2_housing"),
                         ("world", "obstacle")):
        r = out[case]
        assert r["goals"] == 0, (case, r)                        # nothing was sent to the controller
        assert max(abs(x) for x in delta(r)) < 0.01, (case, r)   # and nothing moved
        assert " refused: " in r["message"] and reason in r["message"], (case, r)
        assert r["motion_label"] == r["message"], (case, r)      # shown in the panel
    assert f"[-2.9671, {math.radians(J1_UPPER_DEG):.4f}]" in out["limit"]["message"]   # with the limits


def test_teach_stores_the_current_state_and_teach_from_marker_its_ik(graph):
    out = graph.client("teach", start=[-30.0, 20.0, 40.0], name="Taught", marker_name="FromMarker")
    p = out["point"]
    assert p["name"] == "Taught" and p["joint_names"] == ["joint1", "joint2", "joint3"]
    assert p["positions"] == pytest.approx(out["q"], abs=1e-6)            # the state at the click
    assert [math.degrees(v) for v in p["positions"]] == pytest.approx([-30.0, 20.0, 40.0], abs=0.3)
    assert p["link"] == "tcp" and p["position"] == pytest.approx(out["fk"], abs=1e-9)
    assert out["message"].startswith("taught Taught from the current state")
    # from the marker: IK (collision-checked by the planner), stored without moving
    assert out["marker_fk"] == pytest.approx(out["marker_target"], abs=2e-4)   # the fields' 0.1 mm resolution
    assert out["marker_pose"] == pytest.approx(out["marker_fk"], abs=1e-9)
    assert out["marker_goals"] == 0
    assert out["q_after_marker"] == pytest.approx(out["q"], abs=1e-5)
    assert out["marker_message"].startswith("taught FromMarker from the marker (IK)")


def test_a_two_point_ptp_lin_program_runs_and_the_arm_ends_at_the_last_point(graph):
    out = graph.client("program", start=[0.0, 0.0, 0.0], points={"A": [-30.0, 20.0, 40.0], "B": [-45.0, 10.0, 60.0]},
                       program="# two points\nPTP A VEL 50;\nLIN B VEL 50;\n", last="B")
    assert out["started"] and out["status"] == "finished", out
    assert out["label"] == "finished: 2 steps" and out["progress"] == [2, 2]
    assert out["lines"] == [2, 3] and out["goals"] == 2                   # highlighted lines, one motion each
    assert out["final"] == pytest.approx(out["last"], abs=math.radians(0.5))
    assert math.dist(out["final_tip"], out["last_tip"]) < 2e-3


def test_lin_to_a_point_taught_as_joint_values_only_goes_to_its_forward_kinematics_pose(graph):
    out = graph.client("program", start=[0.0, 0.0, 0.0], points={"A": [-30.0, 20.0, 40.0], "B": [-45.0, 10.0, 60.0]},
                       joints_only=["B"], program="PTP A VEL 50;\nLIN B VEL 50;\n", last="B")
    assert out["started"] and out["status"] == "finished", out
    assert out["goals"] == 2
    assert math.dist(out["final_tip"], out["last_tip"]) < 2e-3          # last_tip: FK of B's joint values


def test_a_syntax_error_at_line_3_column_5_is_reported_and_nothing_moves(graph):
    out = graph.client("syntax", points={"A": [-30.0, 20.0, 40.0], "B": [-45.0, 10.0, 60.0]},
                       program="PTP A VEL 50;\nLIN B;\nPTP ;\nPTP A;\n")
    assert out["started"] is False
    assert out["diagnostics"] == [[3, 5, "expected a point name, got ';'"]]
    assert out["label"] == "1 error: line 3, column 5: expected a point name, got ';'"
    assert "program: line 3, column 5: expected a point name, got ';'" in out["messages"]
    assert out["cursor"] == [3, 5]                                         # the editor shows where
    assert out["goals"] == 0 and out["after"] == pytest.approx(out["before"], abs=1e-6)


def test_stop_halts_the_program_within_the_controllers_stop_time(graph):
    out = graph.client("stop", start=[0.0, 0.0, 0.0], far=[-90.0, 0.0, 0.0], program="PTP StopFar VEL 10;\n",
                       stop_after_deg=10.0)
    assert out["moving"] and out["status"] == "stopped", out
    assert out["label"] == "stopped at line 1, column 5: the arm holds its position"
    # the controller's stop time: its stop_trajectory_duration (0 here: hold the measured position at once) plus
    # the settling of its critically damped error loop (omega_n = 30 rad/s: about 0.2 s) and the cancel's latency
    bound = out["stop_trajectory_duration"] + 0.35
    assert out["stop_to_rest"] is not None and out["stop_to_rest"] < bound, out
    assert abs(out["q_rest"][0] - out["far"][0]) > math.radians(45)        # far from the program's goal
    assert out["q_later"] == pytest.approx(out["q_rest"], abs=math.radians(0.01))   # and it holds
