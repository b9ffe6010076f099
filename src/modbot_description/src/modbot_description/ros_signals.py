"""A rospy node that shuts down on SIGINT/SIGTERM without hanging.

rospy's own handler runs ``rospy.signal_shutdown`` inside the signal handler, i.e. in the main
thread at whatever line it interrupted. When that line holds a publisher connection's lock (the
non-reentrant ``QueuedConnection._lock`` of ``Publisher.publish``: the controller manager publishes
in its main loop, and every node's ``rospy.loginfo`` publishes /rosout), the shutdown closes that
connection, waits for the same lock and the node hangs for ever. Here the handler only starts the
shutdown in a thread of its own, which takes the lock once the interrupted publish releases it.

rospy's shutdown can still hang by itself: a publisher, subscriber or service created while the
master is gone (as when ``modbot up`` dies and takes the master with it) retries its registration
until shutdown, holding the lock the shutdown needs first. So a signalled node that has not exited
``SHUTDOWN_GRACE`` s later says so and exits regardless.
"""
import os
import signal
import sys
import threading
import time

import rospy

SHUTDOWN_GRACE = 10.0       # s: a hang detector; a node's clean shutdown takes well under 1 s


def _exit_if_still_running(signum):
    time.sleep(SHUTDOWN_GRACE)
    print(f"{rospy.get_name()}: still shutting down {SHUTDOWN_GRACE:g} s after signal {signum} "
          f"(rospy retries a registration with a master that is gone): exiting now", file=sys.stderr, flush=True)
    os._exit(1)


def _on_signal(signum, frame):
    threading.Thread(target=rospy.signal_shutdown, args=(f"signal-{signum}",), name="signal_shutdown").start()
    threading.Thread(target=_exit_if_still_running, args=(signum,), name="shutdown_grace", daemon=True).start()


def init_node(name, **kwargs):
    """``rospy.init_node(name, **kwargs)``, with SIGINT and SIGTERM starting rospy's shutdown in a
    thread, and ending the process ``SHUTDOWN_GRACE`` s later if that shutdown hangs."""
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, _on_signal)
    rospy.init_node(name, disable_signals=True, **kwargs)
