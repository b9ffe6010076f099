"""A SIGTERM (the launcher's death signal) or SIGINT that lands while the main thread publishes
stops a node whose ``init_node`` is ``modbot_description.ros_signals.init_node``: rospy's own
handler shuts rospy down inside the handler and deadlocks there on the lock of the publisher
connection the interrupted publish holds (a controller manager survived ``modbot up``'s SIGKILL
so). The signal is raised exactly there, inside the publish, so the race is not left to chance."""
import signal
import subprocess
import sys
import time

import pytest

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
