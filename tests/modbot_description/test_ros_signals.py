"""A node whose ``init_node`` is ``modbot_description.ros_signals.init_node`` ends on SIGTERM (the
launcher's death signal) or SIGINT where rospy's own handler hangs for ever (a controller manager
and a spawner survived ``modbot up``'s SIGKILL so): a signal that lands while the main thread
publishes (the handler deadlocks on the lock of the connection the publish holds; the signal is
raised exactly there, so the race is not left to chance), and a shutdown during a registration
with a master that is gone (rospy retries it holding the lock its shutdown needs first)."""
import os
import signal
import subprocess
import sys
import time

import pytest

from graph_tools import free_port
from modbot_bringup.launcher import Master
from modbot_description.ros_signals import SHUTDOWN_GRACE

NODE = """
import os, signal, sys, threading, time
import rospy
from std_msgs.msg import Empty
from modbot_description.ros_signals import init_node

(init_node if sys.argv[1] == "modbot" else rospy.init_node)("signal_check", anonymous=True)
pub = rospy.Publisher("~out", Empty, queue_size=1)              # a QueuedConnection per subscriber
rospy.Subscriber("~out", Empty, lambda m: None)
while pub.get_num_connections() == 0:
    time.sleep(0.01)
notify = threading.Condition.notify

def notify_then_signal(self, n=1):       # in QueuedConnection.write_data, under the connection's lock
    threading.Condition.notify = notify
    notify(self, n)
    os.kill(os.getpid(), int(sys.argv[2]))

threading.Condition.notify = notify_then_signal
print("publishing", flush=True)
pub.publish(Empty())
while not rospy.is_shutdown():
    time.sleep(0.01)
print("shut down", flush=True)
"""


def _node(env, handler, signum):
    p = subprocess.Popen([sys.executable, "-c", NODE, handler, str(int(signum))], env=env,
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    assert p.stdout.readline() == "publishing\n"
    return p


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_during_a_publish_shuts_the_node_down(module_ros_master, signum):
    rospy_own = _node(module_ros_master, "rospy", signum)        # the premise: rospy's handler hangs there
    node = _node(module_ros_master, "modbot", signum)
    try:
        out = node.communicate(timeout=60)[0]             # a hang detector, not a speed figure
        time.sleep(1.0)
        hung = rospy_own.poll() is None
    finally:
        for p in (node, rospy_own):
            p.kill()
            p.wait()
    assert node.returncode == 0 and "shut down" in out, out
    assert hung, "rospy's own handler no longer deadlocks there: modbot_description.ros_signals may go"


REGISTERING = """
import sys, threading, time
import rospy
from std_msgs.msg import Empty
from modbot_description.ros_signals import init_node

(init_node if sys.argv[1] == "modbot" else rospy.init_node)("signal_check", anonymous=True)
print("up", flush=True)
sys.stdin.readline()                      # the master is gone now
threading.Thread(target=rospy.Publisher, args=("~late", Empty), kwargs={"queue_size": 1}, daemon=True).start()
while not rospy.is_shutdown():
    time.sleep(0.01)
print("shut down", flush=True)
"""


def _registering(env, handler):
    p = subprocess.Popen([sys.executable, "-c", REGISTERING, handler], env=env, stdin=subprocess.PIPE,
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    assert p.stdout.readline() == "up\n"
    return p


def _until(p, text):
    for line in p.stdout:
        if text in line:
            return
    pytest.fail(f"the node ended before {text!r}")


def test_a_node_registering_with_a_master_that_is_gone_still_ends_on_sigterm(tmp_path):
    port = free_port()
    env = dict(os.environ, ROS_MASTER_URI=f"http://127.0.0.1:{port}", ROS_LOG_DIR=str(tmp_path / "ros"),
               ROS_HOME=str(tmp_path / "ros_home"))
    master = subprocess.Popen(["rosmaster", "--core", "-p", str(port)], env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    nodes = []
    try:
        deadline = time.monotonic() + 120
        while not Master(env["ROS_MASTER_URI"]).online():
            assert time.monotonic() < deadline and master.poll() is None, "rosmaster did not start"
            time.sleep(0.1)
        nodes = [_registering(env, handler) for handler in ("rospy", "modbot")]
        master.kill()
        master.wait()
        for p in nodes:
            p.stdin.write("go\n")
            p.stdin.flush()
            _until(p, "Unable to register with master node")     # rospy's retry loop, holding the lock
            p.send_signal(signal.SIGTERM)
        rospy_own, node = nodes
        out = node.communicate(timeout=SHUTDOWN_GRACE + 60)[0]   # a hang detector, not a speed figure
        hung = rospy_own.poll() is None
    finally:
        for p in [master] + nodes:
            p.kill()
            p.wait()
    assert node.returncode == 1 and f"still shutting down {SHUTDOWN_GRACE:g} s after signal 15" in out, out
    assert hung, "rospy's shutdown no longer hangs there: modbot_description.ros_signals may not need the grace"

