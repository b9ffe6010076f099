"""The controller manager's inputs, from the outside: its YAML files (the node and ``modbot up``),
and bad requests to its services on a live graph (load_controller, switch_controller, /sim/spawn)."""
import json
import os
import subprocess
import sys

import pytest

from graph_tools import REPO, stop

CONTROLLERS = os.path.join(REPO, "src", "modbot_control", "config", "thesis_3dof_controllers.yaml")
CLIENT = os.path.join(os.path.dirname(__file__), "cm_inputs_client.py")
UNDECODABLE = b"joint_state_controller:\n  type: \xff\xfe\x00modbot\n"


@pytest.fixture
def files(tmp_path):
    """An undecodable and a malformed YAML file, with the messages they must give."""
    binary, broken = tmp_path / "binary.yaml", tmp_path / "broken.yaml"
    binary.write_bytes(UNDECODABLE)
    broken.write_text("arm_controller: {type: [x\n")
    return {binary: f"{binary}: not valid YAML (byte {UNDECODABLE.index(0xff)}): invalid start byte",
            broken: f"{broken}: not valid YAML (line 2, column 1): expected ',' or ']', but got '<stream end>'"}


def test_modbot_up_refuses_undecodable_and_malformed_files(files):
    for path, message in files.items():
        for argv, says in ((["--controllers", str(path)], f"--controllers {message}"),
                           (["--hw", "dynamixel", "--bus-config", str(path)], message)):
            r = subprocess.run(["modbot", "up", *argv], capture_output=True, text=True, timeout=60)
            assert (r.returncode, r.stdout, r.stderr) == (2, "", f"modbot up: {says}\n"), argv
            assert path.read_bytes() in (UNDECODABLE, b"arm_controller: {type: [x\n")


def test_the_node_refuses_them_in_one_line(ros_master, files):
    """The controller manager itself (what a roslaunch user starts): one FATAL line, exit 2."""
    for path, message in files.items():
        for params in ([f"_controllers:={path}"], ["_hardware:=dynamixel", f"_hardware_options:={{config: {path}}}"]):
            r = subprocess.run(["rosrun", "modbot_control", "controller_manager", "__name:=cm_bad_input", *params],
                               env=ros_master, capture_output=True, text=True, timeout=120)
            assert r.returncode == 2 and "Traceback" not in r.stdout + r.stderr, r.stdout + r.stderr
            fatal = [line for line in (r.stdout + r.stderr).splitlines() if "[FATAL]" in line]
            assert len(fatal) == 1 and fatal[0].endswith(message), fatal


@pytest.fixture
def graph(ros_master, tmp_path):
    """controller_manager (sim, thesis_3dof) allowed one extra package of controllers, + the spawner;
    on its path also a package it is not allowed that leaves a mark when imported."""
    for package, text in (("evil_controllers", f"open({str(tmp_path / 'imported')!r}, 'w').close()\n"),
                          ("good_controllers", "from modbot_control.controllers.joint_state import "
                                               "JointStateController as Good\n")):
        (tmp_path / package).mkdir()
        (tmp_path / package / "__init__.py").write_text(text)
    env = dict(ros_master, PYTHONPATH=f"{tmp_path}{os.pathsep}{ros_master.get('PYTHONPATH', '')}")
    subprocess.run(["rosparam", "set", "/use_sim_time", "true"], env=env, check=True)
    log = open(tmp_path / "cm.log", "w")
    cm = subprocess.Popen(["rosrun", "modbot_control", "controller_manager", "_hardware:=sim", "_config:=thesis_3dof",
                           f"_controllers:={CONTROLLERS}", "_controller_packages:=[good_controllers]"],
                          env=env, stdout=log, stderr=log)
    spawner = subprocess.Popen(["rosrun", "modbot_control", "spawner", "joint_state_controller", "arm_controller",
                                "--no-unload", "--timeout", "300"], env=env, stdout=log, stderr=log)
    try:
        yield env, tmp_path
    finally:
        stop(spawner)
        stop(cm)
        log.close()


def test_bad_requests_are_refused_before_anything_happens(graph):
    env, tmp_path = graph
    r = subprocess.run([sys.executable, CLIENT, "evil_controllers", "good_controllers:Good"], env=env,
                       capture_output=True, text=True, timeout=180)
    assert r.returncode == 0, r.stdout + r.stderr
    out = json.loads(r.stdout.strip().splitlines()[-1])
    log = (tmp_path / "cm.log").read_text()
    # load_controller: a module:Class outside the allowed packages is refused without importing it
    assert not out["load_evil"] and not (tmp_path / "imported").exists()
    assert "package 'evil_controllers' is not one controllers are loaded from (modbot_control, good_controllers)" in log
    assert out["load_good"], log
    # switch_controller: only BEST_EFFORT (1) and STRICT (2); 0 is BEST_EFFORT, as in ros_control
    assert not out["switch_99"] and out["after_99"]["arm_controller"] == "running"
    assert "strictness must be BEST_EFFORT (1) or STRICT (2), got 99" in log
    assert out["switch_0"], log
    # /sim/spawn: a box inside the arm is refused, naming the links, and nothing is created
    inside = out["inside"]
    assert not inside["success"] and not inside["exists"], inside
    assert inside["message"].startswith("object 'inside_the_arm' would overlap the arm (")
    named = inside["message"].split("(", 1)[1].split(")")[0]
    assert named and all(part.split(" by ")[0] in out["links"] for part in named.split(", ")), named
    assert out["moved"] < 0.01                       # rad: the arm stays at rest (a box spawned there pushed it 0.7 rad)
    assert out["clear"] == {"success": True, "message": "spawned box 'clear_of_the_arm'", "exists": True}
