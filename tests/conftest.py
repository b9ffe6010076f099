"""Shared test fixtures: a private rosmaster for integration tests."""
import os
import socket
import subprocess
import time

import pytest

from graph_tools import free_port, stop


@pytest.fixture
def ros_master(tmp_path):
    """A rosmaster of our own on a free port (never 11311); yields the environment to talk to it."""
    port = free_port()
    env = dict(os.environ, ROS_MASTER_URI=f"http://127.0.0.1:{port}", ROS_HOSTNAME="127.0.0.1",
               ROS_LOG_DIR=str(tmp_path / "log"), ROS_HOME=str(tmp_path / "ros_home"))
    env.pop("ROS_IP", None)
    master = subprocess.Popen(["rosmaster", "--core", "-p", str(port)], env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 20.0
    while True:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                break
        if time.time() > deadline or master.poll() is not None:
            stop(master)
            raise RuntimeError("rosmaster did not start")
        time.sleep(0.05)
    try:
        yield env
    finally:
        stop(master)
