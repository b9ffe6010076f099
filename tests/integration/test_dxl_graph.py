"""The controller manager on DynamixelHW over an emulated MX-64(2.0) chain (a separate process on a
pty, spoken to through the real dynamixel_sdk): the same FollowJointTrajectory goal as the
simulation test (jtc_client.py "goal") reaches its target."""
import json
import math
import os
import subprocess
import sys
import time

import pytest
import yaml

from graph_tools import REPO, stop

CONTROLLERS = os.path.join(REPO, "src", "modbot_control", "config", "thesis_3dof_controllers.yaml")
CLIENT = os.path.join(os.path.dirname(__file__), "jtc_client.py")


def test_trajectory_on_the_emulated_servo_bus(ros_master, tmp_path):
    env = ros_master
    link = str(tmp_path / "ttyDXL")
    bus = {"port": link, "baud": 1000000, "protocol": 2.0, "return_delay_time": 0.0,   # SDK timeouts: 16 ms latency
           "joints": [{"name": f"joint{k}", "id": k, "mode": "position", "modes": ["position", "velocity", "current"]}
                      for k in (1, 2, 3)]}
    config = tmp_path / "bus.yaml"
    config.write_text(yaml.safe_dump(bus))
    log = open(tmp_path / "graph.log", "w")
    emulator = subprocess.Popen([sys.executable, "-m", "modbot_control.dxl.emulator", "--ids", "1-3",
                                 "--return-delay-us", "0", "--link", link], env=env, stdout=log, stderr=log)
    procs = [emulator]
    try:
        deadline = time.time() + 30
        while not os.path.exists(link) and time.time() < deadline:
            time.sleep(0.05)
        procs.append(subprocess.Popen(
            ["rosrun", "modbot_control", "controller_manager", "_hardware:=dynamixel", "_config:=thesis_3dof",
             f"_controllers:={CONTROLLERS}", f"_hardware_options:={{config: {config}}}"], env=env, stdout=log, stderr=log))
        procs.append(subprocess.Popen(["rosrun", "modbot_control", "spawner", "joint_state_controller", "arm_controller",
                                       "--no-unload", "--timeout", "60"], env=env, stdout=log, stderr=log))
        r = subprocess.run([sys.executable, CLIENT, "goal"], env=env, capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, r.stdout + r.stderr + (tmp_path / "graph.log").read_text()[-3000:]
        out = json.loads(r.stdout.strip().splitlines()[-1])
    finally:
        for p in reversed(procs):
            stop(p)
        log.close()
    assert out["state"] == 3 and out["error_code"] == 0, out
    assert out["final"] == pytest.approx(out["target"], abs=math.radians(1.0))
