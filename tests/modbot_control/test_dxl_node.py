"""The dxl_emulator node, as a user starts it with rosrun: with and without a ROS master."""
import os
import signal
import subprocess
import time

import dynamixel_sdk as sdk

from graph_tools import free_port, stop


def start_node(env, *args):
    proc = subprocess.Popen(["rosrun", "modbot_control", "dxl_emulator", *args], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return proc, proc.stdout.readline().strip()


def ping(port_name, dxl_id):
    port = sdk.PortHandler(port_name)
    assert port.openPort()
    try:
        return sdk.PacketHandler(2.0).ping(port, dxl_id)
    finally:
        port.closePort()


def test_node_with_a_master_takes_fault_commands(ros_master):
    proc, port = start_node(ros_master, "_ids:=[1,2]", "_protocol:=2.0", "_baud:=1000000")
    try:
        assert ping(port, 2) == (311, sdk.COMM_SUCCESS, 0)
        deadline = time.monotonic() + 20
        while subprocess.run(["rosparam", "get", "/dxl_emulator/port"], env=ros_master,
                             capture_output=True, text=True).stdout.strip() != port:
            assert time.monotonic() < deadline, "the node never set ~port"
            time.sleep(0.2)
        subprocess.run(["rostopic", "pub", "-1", "/dxl_emulator/fault", "std_msgs/String", "data: 'fault 2 overload'"],
                       env=ros_master, check=True, capture_output=True, timeout=30)
        deadline = time.monotonic() + 60                  # a hang detector
        while not ping(port, 2)[2] & 0x80:                # the alert bit of a shutdown servo
            assert time.monotonic() < deadline, "the fault command had no effect"
            time.sleep(0.1)
        assert ping(port, 1)[2] == 0
    finally:
        proc.send_signal(signal.SIGINT)
        assert proc.wait(10) == 0
        stop(proc)


def test_node_without_a_master_serves_alone():
    env = dict(os.environ, ROS_MASTER_URI=f"http://127.0.0.1:{free_port()}")
    proc, port = start_node(env, "_ids:=[3]", "_protocol:=1.0", "_return_delay_us:=0")
    try:
        p = sdk.PortHandler(port)
        assert p.openPort()
        assert sdk.PacketHandler(1.0).ping(p, 3) == (310, sdk.COMM_SUCCESS, 0)
        p.closePort()
    finally:
        proc.send_signal(signal.SIGINT)
        assert proc.wait(10) == 0
    assert "1 x MX-64 (IDs 3) on Protocol 1.0" in proc.stderr.read()


def test_node_rejects_bad_parameters():
    env = dict(os.environ, ROS_MASTER_URI=f"http://127.0.0.1:{free_port()}")
    r = subprocess.run(["rosrun", "modbot_control", "dxl_emulator", "_protocol:=3.0"], env=env,
                       capture_output=True, text=True, timeout=30)
    assert r.returncode == 2 and "invalid choice" in r.stderr
