"""A rospy node that shuts down on SIGINT/SIGTERM without deadlocking.

rospy's own handler runs ``rospy.signal_shutdown`` inside the signal handler, i.e. in the main
thread at whatever line it interrupted. When that line holds a publisher connection's lock (the
non-reentrant ``QueuedConnection._lock`` of ``Publisher.publish``: the controller manager publishes
/clock at 100 Hz from its main loop, and every node's ``rospy.loginfo`` publishes /rosout), the
shutdown closes that connection, waits for the same lock and the node hangs for ever; a SIGTERM
from the launcher's PR_SET_PDEATHSIG then leaves it running. Here the handler only starts the
shutdown in a thread of its own, which takes the lock once the interrupted publish releases it.
"""
import signal
import threading

import rospy


def init_node(name, **kwargs):
    """``rospy.init_node(name, **kwargs)``, with SIGINT and SIGTERM starting rospy's shutdown in a thread."""
    def shut_down(signum, frame):
        threading.Thread(target=rospy.signal_shutdown, args=(f"signal-{signum}",), name="signal_shutdown").start()
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, shut_down)
    rospy.init_node(name, disable_signals=True, **kwargs)
