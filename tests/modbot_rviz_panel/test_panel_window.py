"""``rosrun modbot_rviz_panel panel``: the window opens with a master and /robot_description,
embeds the real RViz under Xvfb (OpenGL by Mesa), opens the panel alone without a display, and
closes cleanly on SIGINT."""
import os
import queue
import shutil
import subprocess
import threading
import time

import pytest
import rosgraph

from graph_tools import stop
from modbot_description import build_urdf, load_config


def _lines(proc):
    q = queue.Queue()

    def read():
        for line in proc.stdout:
            q.put(line.rstrip("\n"))
        q.put(None)
    threading.Thread(target=read, daemon=True).start()
    return q


def _wait_for(q, text, timeout, seen):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            line = q.get(timeout=0.1)
        except queue.Empty:
            continue
        if line is None:
            return None
        seen.append(line)
        if text in line:
            return line
    return None


def _run_panel(env, tmp_path, expect, then=None):
    rosgraph.Master("/panel_window_test", master_uri=env["ROS_MASTER_URI"]).setParam(
        "/robot_description", build_urdf(load_config("thesis_3dof")))
    p = subprocess.Popen(["rosrun", "modbot_rviz_panel", "panel", f"_points_db:={tmp_path / 'points.db'}",
                          "_timeout:=10"], env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    seen = []
    try:
        lines = _lines(p)
        line = _wait_for(lines, expect, 60, seen)
        assert line is not None, "\n".join(seen[-40:])
        if then is not None:
            assert _wait_for(lines, then, 10, seen) is not None, "\n".join(seen[-40:])
        assert p.poll() is None                                  # the window is up
    finally:
        stop(p, timeout=60.0)                                    # exit 0: it closed on SIGINT by itself
    assert p.returncode == 0, "\n".join(seen[-40:])
    return line


def test_the_node_opens_the_panel_alone_without_a_display(ros_master, tmp_path):
    env = dict(ros_master, QT_QPA_PLATFORM="offscreen")
    env.pop("DISPLAY", None)
    line = _run_panel(env, tmp_path, "panel: RViz not shown")
    assert line.endswith(f"panel: RViz not shown: no display (Qt platform 'offscreen'); the panel runs alone; "
                         f"points in {tmp_path / 'points.db'}")


@pytest.mark.skipif(shutil.which("Xvfb") is None, reason="needs Xvfb (Debian xvfb)")
def test_the_node_embeds_rviz_under_xvfb(ros_master, tmp_path):
    if not hasattr(pytest.importorskip("rviz", reason="needs python3-rviz"), "bindings"):
        pytest.skip("needs python3-rviz")
    display = next(n for n in range(90, 200) if not os.path.exists(f"/tmp/.X11-unix/X{n}")
                   and not os.path.exists(f"/tmp/.X{n}-lock"))
    xvfb = subprocess.Popen(["Xvfb", f":{display}", "-screen", "0", "1280x800x24", "-nolisten", "tcp"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60                         # a hang detector
        while not os.path.exists(f"/tmp/.X11-unix/X{display}"):
            assert time.monotonic() < deadline and xvfb.poll() is None, "Xvfb did not start"
            time.sleep(0.05)
        env = dict(ros_master, DISPLAY=f":{display}")
        env.pop("QT_QPA_PLATFORM", None)
        line = _run_panel(env, tmp_path, "panel: RViz",
                          then="panel: RViz embedded: Grid, RobotModel, TF, Planned path, Planning scene, "
                               "Teaching marker")
        assert "panel: RViz embedded;" in line, line
    finally:
        stop(xvfb)
