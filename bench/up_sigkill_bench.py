"""How often a SIGKILL of `modbot up` during start-up leaves a node running (the CI flake).

Runs `modbot up` (its own master on a free port) ``--runs`` times and SIGKILLs it at a random
moment ``--window`` s after the controller manager is ready: the spawner is then starting, the
controller manager publishes /clock to it and creates the controllers' topics as the master dies
(the moment of the two rospy hangs, docs/RESULTS.md). Every process it had started must be gone
``--grace`` s later (their PR_SET_PDEATHSIG is SIGTERM); it prints each survivor's command line
and the load, and exits 1 if there was one.

    python bench/up_sigkill_bench.py [--runs 10] [--window 0.7 1.8] [--grace 20]
"""
import argparse
import os
import random
import signal
import socket
import subprocess
import sys
import tempfile
import time


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def children(pid):
    found = set()
    for entry in filter(str.isdigit, os.listdir("/proc")):
        try:
            with open(f"/proc/{entry}/stat") as f:
                if int(f.read().rsplit(")", 1)[1].split()[1]) == pid:
                    found.add(int(entry))
        except (OSError, IndexError):
            pass
    return found


def running(pid):
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def once(delay, grace):
    """The PIDs still running ``grace`` s after `modbot up` was SIGKILLed ``delay`` s after the
    controller manager was ready, and how many it had started."""
    tmp = tempfile.mkdtemp(prefix="up_sigkill_")
    env = dict(os.environ, ROS_MASTER_URI=f"http://127.0.0.1:{free_port()}", ROS_LOG_DIR=f"{tmp}/ros",
               ROS_HOME=f"{tmp}/home")
    env.pop("ROS_IP", None)
    env.pop("ROS_HOSTNAME", None)
    with open(f"{tmp}/out", "w") as out:
        up = subprocess.Popen(["modbot", "up", "--log-dir", f"{tmp}/logs"], env=env, stdout=out, stderr=subprocess.STDOUT)
    seen = set()
    with open(f"{tmp}/out") as out:
        text = ""
        while "  controller_manager " not in text and up.poll() is None:
            seen |= children(up.pid)
            text += out.read()
            time.sleep(0.005)
    killed_at = time.monotonic() + delay
    while time.monotonic() < killed_at:
        seen |= children(up.pid)
        time.sleep(0.005)
    seen |= children(up.pid)
    up.kill()
    up.wait()
    deadline = time.monotonic() + grace
    while any(map(running, seen)) and time.monotonic() < deadline:
        time.sleep(0.1)
    left = [p for p in seen if running(p)]
    for p in left:                                  # only processes this run started
        with open(f"/proc/{p}/cmdline") as f:
            print("   still running:", f.read().replace("\0", " ")[:160], flush=True)
        os.kill(p, signal.SIGKILL)
    return left, len(seen)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--window", type=float, nargs=2, default=(0.7, 1.8), metavar=("FROM", "TO"))
    ap.add_argument("--grace", type=float, default=20.0, help="seconds the nodes have to exit (default 20)")
    args = ap.parse_args()
    print(f"uptime: {subprocess.run(['uptime'], capture_output=True, text=True).stdout.strip()}", flush=True)
    survivors = 0
    for run in range(args.runs):
        delay = random.uniform(*args.window)
        left, started = once(delay, args.grace)
        survivors += bool(left)
        print(f"run {run + 1}: killed {delay:.2f} s after the controller manager was ready, {started} processes, "
              f"{len(left)} still running after {args.grace:g} s", flush=True)
    print(f"{survivors} of {args.runs} runs left a process running; "
          f"uptime: {subprocess.run(['uptime'], capture_output=True, text=True).stdout.strip()}")
    return 1 if survivors else 0


if __name__ == "__main__":
    sys.exit(main())
