"""Helpers for tests that start processes: the repository path, a free port, stopping by PID.

(A module of its own rather than conftest.py, so that ``from graph_tools import stop`` finds it
whatever other conftest.py files pytest has imported.)
"""
import os
import socket
import subprocess

REPO = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def stop(proc, timeout=5.0):
    """Stop a process we started, by its PID (SIGINT, then SIGKILL)."""
    if proc.poll() is None:
        proc.send_signal(2)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
