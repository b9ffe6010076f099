"""The gripper server with a live rosmaster: real actionlib goals against the firmware emulator.

The emulator runs in this process (it needs no ROS) so that the tests can put an object between
the fingers and pull the cable. The server opens it through a symlink, which stands in for a
udev name such as /dev/serial/by-id/...: after a replug the emulator is on a new pty, and the link
follows it. The server (``rosrun modbot_gripper gripper_server``) and the actionlib client
(``gripper_client.py``) are subprocesses.
"""
import json
import os
import select
import subprocess
import sys
import time

import pytest

from graph_tools import stop
from modbot_gripper.emulator import Emulator, gripper_kinematics

CLIENT = os.path.join(os.path.dirname(__file__), "gripper_client.py")
KIN = gripper_kinematics()
SUCCEEDED, PREEMPTED, ABORTED, REJECTED = 3, 2, 4, 5
SLEW = 100.0                      # deg/s: a full stroke takes 1.8 s, long enough to act during a goal


class ClientProcess:
    """gripper_client.py: one JSON command per line in, one JSON answer per line out."""

    def __init__(self, env, log):
        self.proc = subprocess.Popen([sys.executable, CLIENT], env=env, stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, stderr=log, text=True)
        ready = self._read(60.0)
        assert ready == {"ready": True}, ready

    def _read(self, timeout):
        readable, _, _ = select.select([self.proc.stdout], [], [], timeout)
        assert readable, "the gripper client did not answer"
        line = self.proc.stdout.readline()
        assert line, "the gripper client exited"
        return json.loads(line)

    def __call__(self, op, timeout=30.0, **args):
        self.proc.stdin.write(json.dumps(dict(args, op=op)) + "\n")
        self.proc.stdin.flush()
        out = self._read(timeout)
        assert "error" not in out, out
        return out

    def close(self):
        try:
            self.proc.stdin.close()
        except OSError:
            pass
        stop(self.proc)


def start_server(env, port, log, *params):
    return subprocess.Popen(["rosrun", "modbot_gripper", "gripper_server", f"_port:={port}",
                             "_reconnect_interval:=0.2", "_boot_timeout:=1.0", *params],
                            env=env, stdout=log, stderr=log)


def relink(link, target):
    tmp = f"{link}.new"
    os.symlink(target, tmp)
    os.replace(tmp, link)


@pytest.fixture
def rig(ros_master, tmp_path):
    """(emulator, client, server process, symlink, log path) with the server up and the client ready."""
    log_path = tmp_path / "gripper.log"
    log = open(log_path, "w")
    link = str(tmp_path / "ttyGRIPPER")
    procs = []
    with Emulator(seed=7, init_settle_s=0.1, slew_deg_s=SLEW) as emulator:
        relink(link, emulator.port)
        try:
            server = start_server(ros_master, link, log)
            procs.append(server)
            client = ClientProcess(ros_master, log)
            procs.append(client)
            yield emulator, client, server, link, log_path
        finally:
            for p in reversed(procs):
                p.close() if isinstance(p, ClientProcess) else stop(p)
            log.close()


def test_gripping_an_object_succeeds_stalled_and_the_fingers_show_on_joint_states(rig):
    emulator, client, _, _, _ = rig
    emulator.set_object(0.020)
    sent = time.time()
    out = client("goal", id="grip", position=0.0, max_effort=0.0)
    assert out["state"] == SUCCEEDED, out
    assert out["result"]["stalled"] and not out["result"]["reached_goal"]
    assert 0.017 <= out["result"]["position"] <= 0.0201 and out["result"]["effort"] > 20.0
    assert out["text"].startswith("gripped at") and "0.8 A threshold" in out["text"]
    assert emulator.physical_angle_deg == pytest.approx(KIN.servo_for_opening(0.020))
    # feedback at the 10 Hz default while the fingers closed (about 1.2 s to the object)
    stamps = [t for t, _ in out["feedback"]]
    assert len(stamps) >= 6
    gaps = sorted(b - a for a, b in zip(stamps, stamps[1:]))
    assert gaps[len(gaps) // 2] == pytest.approx(0.1, abs=0.05)          # 10 Hz: the median, as gaps get jitter
    joints = client("joints", after=time.time() + 0.1)["joints"]
    angle = KIN.servo_for_opening(out["result"]["position"])
    assert joints == pytest.approx(KIN.joint_angles(angle), abs=1e-3) and time.time() > sent


def test_an_empty_close_aborts_with_nothing_gripped(rig):
    emulator, client, _, _, _ = rig
    out = client("goal", id="empty", position=0.0, max_effort=50.0)
    assert out["state"] == ABORTED, out
    assert out["result"]["reached_goal"] and not out["result"]["stalled"]
    assert out["text"].startswith("nothing gripped: the fingers closed fully (0.0 mm)")
    assert emulator.physical_angle_deg == 180.0


def test_a_goal_outside_the_reachable_opening_is_rejected_with_the_range(rig):
    emulator, client, _, _, _ = rig
    out = client("goal", id="wide", position=0.08)
    assert out["state"] == REJECTED
    assert out["text"] == "position 0.08 m is outside the gripper's reachable opening [0.0000, 0.0447] m"
    out = client("goal", id="negative", position=0.02, max_effort=-3.0)
    assert out["state"] == REJECTED and "max_effort -3.0 N must be >= 0" in out["text"]
    assert emulator.physical_angle_deg == 0.0                        # nothing moved


def test_an_unplug_aborts_the_goal_with_the_timeout_reason_and_the_server_reconnects(rig):
    emulator, client, server, link, log_path = rig
    client("send", id="close", position=0.0)
    assert client("feedback", id="close", count=3)["count"] >= 3     # the fingers are moving
    os.remove(link)                                                 # the device node goes with the cable
    emulator.disconnect()
    out = client("wait", id="close")
    assert out["state"] == ABORTED, out
    assert out["text"].startswith(f"no commanded angle and current from the gripper on {link} within the 1 s timeout")
    assert f"gripper port {link} failed" in out["text"] and "was it unplugged?" in out["text"]
    assert not out["result"]["reached_goal"] and not out["result"]["stalled"]
    refused = client("goal", id="unplugged", position=0.03)
    assert refused["state"] == ABORTED and refused["text"].startswith("the gripper is not connected: cannot open")
    relink(link, emulator.reconnect())                              # plugged in again, on a new pty
    deadline = time.time() + 60.0                                   # a hang detector
    while True:
        out = client("goal", id="again", position=0.03)
        if out["state"] == SUCCEEDED:
            break
        assert time.time() < deadline, f"the server did not reconnect: {out}"
        time.sleep(0.2)
    assert KIN.opening(emulator.physical_angle_deg) == pytest.approx(0.03, abs=3e-4)
    assert server.poll() is None
    assert "gripper reconnected" in log_path.read_text()


def test_a_new_goal_preempts_the_running_one_and_a_cancel_holds(rig):
    emulator, client, _, _, _ = rig
    client("send", id="first", position=0.0)
    client("feedback", id="first", count=3)
    second = client("goal", id="second", position=0.040)
    first = client("wait", id="first")
    assert first["state"] == PREEMPTED and "newer goal" in first["text"]
    assert second["state"] == SUCCEEDED and second["result"]["position"] == pytest.approx(0.040, abs=3e-4)
    client("send", id="third", position=0.0)
    client("feedback", id="third", count=5)
    client("cancel", id="third")
    third = client("wait", id="third")
    assert third["state"] == PREEMPTED and third["text"].startswith("canceled: holding at")
    time.sleep(0.1)
    held = emulator.physical_angle_deg
    assert 20.0 < held < 170.0
    time.sleep(0.5)
    assert emulator.physical_angle_deg == pytest.approx(held, abs=0.5)


def test_the_open_and_close_services(rig):
    emulator, client, _, _, _ = rig
    emulator.set_object(0.030)
    closed = client("service", name="close")
    assert closed["success"] and closed["message"].startswith("gripped at")
    opened = client("service", name="open")
    assert opened["success"] and opened["message"] == "reached 44.7 mm"
    emulator.set_object(None)
    empty = client("service", name="close")
    assert not empty["success"] and empty["message"].startswith("nothing gripped")


def test_a_missing_port_is_one_line_and_exit_2_unless_retry_is_set(ros_master, tmp_path):
    r = subprocess.run(["rosrun", "modbot_gripper", "gripper_server", "_port:=/dev/ttyNOPE"], env=ros_master,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert r.stderr.splitlines() == ["gripper_server: cannot open gripper port /dev/ttyNOPE: could not open port "
                                     "/dev/ttyNOPE: [Errno 2] No such file or directory: '/dev/ttyNOPE' "
                                     "(is the gripper plugged in? _retry:=true waits for it)"]
    link = str(tmp_path / "ttyLATE")
    with open(tmp_path / "retry.log", "w") as log, Emulator(seed=8, init_settle_s=0.1) as emulator:
        server = start_server(ros_master, link, log, "_retry:=true")
        client = None
        try:
            time.sleep(2.0)
            assert server.poll() is None                            # still waiting for its port
            relink(link, emulator.port)
            client = ClientProcess(ros_master, log)
            out = client("goal", id="late", position=0.02)
            assert out["state"] == SUCCEEDED, out
        finally:
            if client is not None:
                client.close()
            stop(server)
