"""`modbot up`: the command lines it prints (the ones a user can run by hand), its checks of the
arguments, and from the outside its process lifetime: every signal (SIGINT, SIGTERM, SIGHUP; at
once, also during start-up) and even a SIGKILL leave no process it started; a master it did not
start is refused unless --reuse-master. One full graph serves several checks (rosout, --points)."""
import os
import re
import signal
import subprocess
import sys
import time

import pytest

from graph_tools import REPO, free_port
from modbot_bringup.launcher import Master


def _print(*args, uri=None):
    env = dict(os.environ, ROS_MASTER_URI=uri or f"http://127.0.0.1:{free_port()}")     # no master answers there
    out = subprocess.run(["modbot", "up", "--print", *args], capture_output=True, text=True, env=env, timeout=60)
    assert out.returncode == 0, out.stderr
    return out.stdout.splitlines()


def test_print_lists_every_node_in_start_order_as_rosrun_would_start_it():
    port = free_port()
    lines = _print(uri=f"http://127.0.0.1:{port}")
    names = [line.split()[0] if not line.startswith("rosrun") else line.split()[2] for line in lines]
    assert names == ["rosmaster", "rosout", "rosparam", "upload", "controller_manager", "spawner",
                     "robot_state_publisher", "planner"]
    assert lines[0] == f"rosmaster --core -p {port}"          # no master answers there: modbot up starts one


def test_print_with_the_gripper_panel_rviz_and_the_servo_bus():
    lines = _print("--gripper", "sim", "--panel", "--rviz", "--controller", "computed_torque_controller")
    text = "\n".join(lines)
    assert "spawner joint_state_controller computed_torque_controller gripper_controller" in text
    assert "planner _controller:=computed_torque_controller" in text
    assert "gripper_server _driver:=sim" in text and "rosrun modbot_rviz_panel panel" in text
    assert re.search(r"rosrun rviz rviz -d \S+modbot\.rviz$", text, re.M)
    lines = _print("--hw", "dynamixel", "--port", "/dev/ttyUSB0")
    cm = next(line for line in lines if "controller_manager _hardware:=dynamixel" in line)
    assert "dxl_thesis_3dof.yaml, port: /dev/ttyUSB0}" in cm
    assert "rosparam set /use_sim_time false" in lines        # a reused master may hold true from a sim run
    assert "gripper_server _driver:=serial _port:=/dev/ttyACM0" in "\n".join(_print("--gripper", "serial:/dev/ttyACM0"))


def test_print_passes_the_point_store_to_the_planner_and_the_panel(tmp_path):
    lines = _print("--points", str(tmp_path / "cell.db"), "--panel")
    store = f"_points_db:={tmp_path / 'cell.db'}"
    assert [line.split()[2] for line in lines if line.endswith(store)] == ["planner", "panel"]


def _main(monkeypatch, capsys, *argv):
    """``modbot ARGV`` in this process (as cheap as a unit test; no master answers): (status, stdout, stderr)."""
    from modbot_bringup.cli import main
    monkeypatch.setenv("ROS_MASTER_URI", f"http://127.0.0.1:{free_port()}")
    status = main(list(argv))
    out, err = capsys.readouterr()
    return status, out, err


@pytest.mark.parametrize("args, says", [
    (["--config", "nope"], "nope: no such configuration"),
    (["--controllers", "/nonexistent.yaml"], "--controllers /nonexistent.yaml: cannot read: No such file"),
    (["--controllers", sys.executable], ": not valid YAML (byte "),
    (["--controller", "arm_controllr"], "no arm_controllr in it (it has: joint_state_controller, arm_controller"),
    (["--log-dir", "/etc/hostname/logs"], "--log-dir /etc/hostname/logs: /etc/hostname is not a directory"),
    (["--hw", "dynamixel", "--bus-config", "/nonexistent.yaml"], "--bus-config /nonexistent.yaml: no such file"),
    (["--ready-timeout", "0"], "--ready-timeout must be a positive number of seconds"),
    (["--points", "/etc"], "--points /etc: is a directory"),
])
def test_print_checks_every_argument_in_one_line_with_exit_2(monkeypatch, capsys, args, says):
    status, out, err = _main(monkeypatch, capsys, "up", "--print", *args)
    assert status == 2 and out == "", out + err
    assert err.count("\n") == 1 and says in err and "Traceback" not in err, err


def test_a_missing_serial_device_is_refused_before_anything_starts(monkeypatch, capsys, tmp_path):
    for args, says in ((["--hw", "dynamixel", "--port", "/dev/ttyNOPE"], "--port /dev/ttyNOPE: no such device"),
                       (["--gripper", "serial:/dev/ttyNOPE"], "--gripper serial:/dev/ttyNOPE: no such device")):
        status, out, err = _main(monkeypatch, capsys, "up", "--log-dir", str(tmp_path), *args)
        assert status == 2 and out == "" and err == f"modbot up: {says}\n", out + err


@pytest.mark.parametrize("command, option", [("up", "--log-dir"), ("demo", "--output")])
@pytest.mark.parametrize("place", ["/proc", "a_file"])
def test_an_output_directory_on_proc_or_on_a_file_is_one_line_and_exit_2(monkeypatch, capsys, tmp_path, command,
                                                                          option, place):
    target = tmp_path / "a_file"
    target.write_bytes(b"precious\n")
    path = "/proc" if place == "/proc" else str(target)
    status, out, err = _main(monkeypatch, capsys, command, option, path)
    assert status == 2 and out == "", out + err
    assert err.count("\n") == 1 and f"{option} {path}" in err and "Traceback" not in err, err
    assert target.read_bytes() == b"precious\n"


def test_every_argument_of_up_has_a_help_line_and_up_a_description():
    from modbot_bringup.cli import parser
    up = next(a for a in parser()._actions if a.dest == "command").choices["up"]
    assert up.description
    assert not [a.option_strings for a in up._actions if not a.help]


def _children(pid):
    """PIDs whose parent is ``pid`` (the nodes modbot up started, its own and those it starts now)."""
    found = []
    for entry in os.listdir("/proc"):
        try:
            with open(f"/proc/{entry}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue
        if int(fields[1]) == pid:
            found.append(int(entry))
    return found


def _running(pids):
    alive = []
    for p in pids:
        try:
            with open(f"/proc/{p}/stat") as f:
                if f.read().rsplit(")", 1)[1].split()[0] != "Z":
                    alive.append(p)
        except OSError:
            pass
    return alive


def _gone(pids, within=30.0):
    """The PIDs still running after waiting up to ``within`` s for them to exit (a bound, not a figure)."""
    deadline = time.monotonic() + within
    while _running(pids) and time.monotonic() < deadline:
        time.sleep(0.1)
    return _running(pids)


class Up:
    """`modbot up ARGS` as a user runs it; lines() reads its output up to a line."""

    def __init__(self, env, *args, log_dir):
        self.proc = subprocess.Popen(["modbot", "up", "--log-dir", str(log_dir), *args], cwd=REPO, env=env,
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.output = []

    def until(self, text):
        for line in self.proc.stdout:
            self.output.append(line)
            if text in line:
                return
        pytest.fail(f"modbot up ended before {text!r}:\n{''.join(self.output)}")

    def pids(self):
        return sorted(set(_children(self.proc.pid)) | {int(p) for p in re.findall(r"\(pid (\d+)\)", "".join(self.output))})

    def finish(self, timeout=60):
        rest = self.proc.communicate(timeout=timeout)[0]
        self.output.append(rest)
        return "".join(self.output)

    def kill(self, pids=()):
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        for p in _running(pids):          # only processes this test started (through modbot up)
            os.kill(p, signal.SIGKILL)


def _env(tmp_path, port):
    env = dict(os.environ, ROS_MASTER_URI=f"http://127.0.0.1:{port}", ROS_LOG_DIR=str(tmp_path / "ros"),
               ROS_HOME=str(tmp_path / "ros_home"))
    env.pop("ROS_IP", None)
    env.pop("ROS_HOSTNAME", None)
    return env


@pytest.fixture(scope="module")
def graph(tmp_path_factory):
    """One full `modbot up --points FILE` (its own master), shared by the checks below; the last one stops it."""
    tmp = tmp_path_factory.mktemp("up")
    store = tmp / "cell.db"
    from modbot_program.points import PointStore
    with PointStore(str(store)) as points:
        points.teach("P_up", ["joint1", "joint2", "joint3"], [0.4, 0.2, -0.3])
    env = _env(tmp, free_port())
    up = Up(env, "--points", str(store), log_dir=tmp / "logs")
    try:
        up.until("all nodes ready")
        yield up, env, tmp, up.pids()
    finally:
        up.kill(up.pids())


LOG_AND_LISTEN = """
import sys, rospy
from rosgraph_msgs.msg import Log
rospy.init_node("rosout_check")
seen = []
rospy.Subscriber("/rosout_agg", Log, lambda m: seen.append(m) if m.msg == sys.argv[1] else None)
rate = rospy.Rate(5)
for _ in range(100):
    rospy.loginfo(sys.argv[1])
    if seen:
        print(seen[0].name)
        sys.exit(0)
    rate.sleep()
sys.exit("never saw it on /rosout_agg")
"""


def test_a_nodes_loginfo_reaches_rosout_agg_and_rosout_log(graph):
    up, env, tmp, _ = graph
    r = subprocess.run([sys.executable, "-c", LOG_AND_LISTEN, "hello from a user's node"], env=env,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and r.stdout.splitlines()[-1] == "/rosout_check", r.stdout + r.stderr
    assert "hello from a user's node" in (tmp / "ros" / "rosout.log").read_text()


def test_named_goals_come_from_the_store_given_with_points(graph):
    up, env, tmp, _ = graph
    r = subprocess.run(["rosservice", "call", "/planner/ptp", "{goal: {type: named, name: P_up}}"], env=env,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and "success: True" in r.stdout, r.stdout + r.stderr


def test_sighup_closing_the_terminal_stops_every_process_like_sigterm(graph):
    up, env, tmp, pids = graph
    assert len(pids) == 8
    up.proc.send_signal(signal.SIGHUP)
    out = up.finish(timeout=30)
    assert up.proc.returncode == 0 and out.rstrip().endswith("modbot up: stopped"), out
    assert not _gone(pids, within=1.0)
    assert not Master(env["ROS_MASTER_URI"]).online()


def test_a_master_modbot_up_did_not_start_is_refused_unless_reuse_master(ros_master):
    for args in ([], ["--print"]):
        r = subprocess.run(["modbot", "up", *args], capture_output=True, text=True, env=ros_master, timeout=60)
        assert r.returncode == 2 and r.stdout == "", r.stdout + r.stderr
        pid = Master(ros_master["ROS_MASTER_URI"]).pid()
        assert r.stderr == (f"modbot up: a ROS master already answers at {ros_master['ROS_MASTER_URI']} (pid {pid}), "
                            f"one modbot up did not start: stop it, or pass --reuse-master to start the nodes on it\n")
    lines = subprocess.run(["modbot", "up", "--print", "--reuse-master"], capture_output=True, text=True,
                           env=ros_master, timeout=60).stdout.splitlines()
    assert lines[0] == "rosparam set /use_sim_time true"        # no second master, and rosout already runs


def test_sigterm_during_start_up_stops_at_once_and_leaves_a_reused_master_running(ros_master, tmp_path):
    up = Up(ros_master, "--reuse-master", log_dir=tmp_path / "logs")
    pids = []
    try:
        up.until("  upload ")                    # then the controller manager starts
        pids = up.pids()
        deadline = time.monotonic() + 30.0
        while len(pids) < 3 and time.monotonic() < deadline:
            time.sleep(0.05)
            pids = up.pids()
        up.proc.send_signal(signal.SIGTERM)
        out = up.finish(timeout=30)
    finally:
        up.kill(pids)
    assert up.proc.returncode == 0 and out.rstrip().endswith("modbot up: stopped"), out
    assert "all nodes ready" not in out and "planner" not in out     # nothing more was started
    assert len(pids) == 3 and not _gone(pids, within=1.0)            # use_sim_time, upload, controller_manager
    assert Master(ros_master["ROS_MASTER_URI"]).online()             # not ours to stop


@pytest.mark.parametrize("after, started", [("  rosmaster ", 1), ("  controller_manager ", 5)])
def test_sigkill_of_modbot_up_leaves_no_node_running(tmp_path, after, started):
    """Killed at two moments of the start-up: every node gets its SIGTERM (PR_SET_PDEATHSIG) while
    the next one starts (the spawner: the controller manager then publishes /clock to it, creates
    the controllers' topics, and its master is gone; test_ros_signals has both hangs that caused)."""
    up = Up(_env(tmp_path, free_port()), log_dir=tmp_path / "logs")
    pids = []
    try:
        up.until(after)                          # that node is ready, the next one is starting
        pids = up.pids()
        up.proc.kill()
        up.proc.wait()
        left = _gone(pids)
    finally:
        up.kill(pids)
    assert len(pids) >= started and not left, f"still running after modbot up was killed: {left}"


def test_ready_timeout_reports_the_node_and_its_log_and_stops_what_started(ros_master, tmp_path):
    up = Up(ros_master, "--reuse-master", "--ready-timeout", "0.01", log_dir=tmp_path / "logs")
    try:
        out = up.finish(timeout=60)
    finally:
        up.kill()
    assert up.proc.returncode == 1, out
    name, log = re.search(r"modbot up: (\S+) (?:was not ready|did not finish) within 0.01 s "
                          r"\(--ready-timeout\); the end of (\S+):", out).groups()
    assert log == str(tmp_path / "logs" / f"{name}.log")
    assert Master(ros_master["ROS_MASTER_URI"]).online()
