#!/usr/bin/env python3
"""A real actionlib / service client of the gripper server, for the integration tests.

Run as a subprocess (rospy allows one node per process). It prints ``{"ready": true}`` once
``/gripper/gripper_action`` is up. It then reads one JSON command per line on stdin and
answers each with one JSON line on stdout:

- ``{"op": "send", "id": "a", "position": 0.0, "max_effort": 0.0}``: send a goal, do not wait.
- ``{"op": "wait", "id": "a", "timeout": 10}``: wait for the goal's end. Gives its state, text,
  result and the stamps of its feedback messages.
- ``{"op": "goal", ...}``: send and wait.
- ``{"op": "feedback", "id": "a", "count": 1, "timeout": 5}``: wait for that much feedback.
- ``{"op": "cancel", "id": "a"}``: cancel the goal.
- ``{"op": "service", "name": "open" | "close", "timeout": 10}``: call ``/gripper/<name>``.
- ``{"op": "joints", "after": T, "timeout": 5}``: the latest ``/gripper/joint_states`` received after
  wall time T.
"""
import json
import sys
import threading
import time

import actionlib
import rospy
from actionlib import CommState
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from control_msgs.msg import GripperCommandAction, GripperCommandGoal

ACTION = "/gripper/gripper_action"


class Client:
    def __init__(self):
        self.client = actionlib.ActionClient(ACTION, GripperCommandAction)
        self.goals = {}                   # id -> {"handle", "feedback": [stamps]}
        self.lock = threading.Lock()
        self.joints = None                # (wall time, {name: position})
        rospy.Subscriber("/gripper/joint_states", JointState, self._on_joints, queue_size=10)

    def _on_joints(self, msg):
        with self.lock:
            self.joints = (time.time(), dict(zip(msg.name, msg.position)))

    def send(self, id, position, max_effort=0.0):
        goal = GripperCommandGoal()
        goal.command.position, goal.command.max_effort = position, max_effort
        entry = {"feedback": []}

        def on_feedback(handle, feedback):
            entry["feedback"].append((time.time(), feedback.position))

        entry["handle"] = self.client.send_goal(goal, feedback_cb=on_feedback)
        self.goals[id] = entry
        return {"sent": id}

    def wait(self, id, timeout=10.0):
        entry = self.goals[id]
        handle = entry["handle"]
        deadline = time.time() + timeout
        while handle.get_comm_state() != CommState.DONE:
            if time.time() > deadline or rospy.is_shutdown():
                return {"state": None, "text": "client timeout"}
            time.sleep(0.01)
        r = handle.get_result()
        return {"state": handle.get_goal_status(), "text": handle.get_goal_status_text(),
                "result": None if r is None else {"position": r.position, "effort": r.effort,
                                                  "stalled": r.stalled, "reached_goal": r.reached_goal},
                "feedback": list(entry["feedback"])}

    def feedback(self, id, count=1, timeout=5.0):
        entry = self.goals[id]
        deadline = time.time() + timeout
        while len(entry["feedback"]) < count and time.time() < deadline:
            time.sleep(0.005)
        return {"count": len(entry["feedback"])}

    def cancel(self, id):
        self.goals[id]["handle"].cancel()
        return {"canceled": id}

    def service(self, name, timeout=10.0):
        service = f"/gripper/{name}"
        rospy.wait_for_service(service, timeout)
        r = rospy.ServiceProxy(service, Trigger)()
        return {"success": r.success, "message": r.message}

    def joints_after(self, after=0.0, timeout=5.0):
        deadline = time.time() + timeout
        while time.time() < deadline:
            with self.lock:
                if self.joints is not None and self.joints[0] > after:
                    return {"stamp": self.joints[0], "joints": self.joints[1]}
            time.sleep(0.01)
        return {"stamp": None, "joints": None}


def main():
    rospy.init_node("gripper_test_client", anonymous=True)
    c = Client()
    if not c.client.wait_for_server(rospy.Duration(30)):
        print(json.dumps({"ready": False}), flush=True)
        return 1
    deadline = time.time() + 60.0            # wait_for_server does not wait for the feedback connection
    while c.client.feedback_sub.get_num_connections() < 1 and time.time() < deadline:
        time.sleep(0.01)
    print(json.dumps({"ready": True}), flush=True)
    for line in sys.stdin:
        cmd = json.loads(line)
        op = cmd.pop("op")
        try:
            if op == "goal":
                c.send(cmd["id"], cmd["position"], cmd.get("max_effort", 0.0))
                out = c.wait(cmd["id"], cmd.get("timeout", 10.0))
            elif op == "joints":
                out = c.joints_after(cmd.get("after", 0.0), cmd.get("timeout", 5.0))
            else:
                out = getattr(c, op)(**cmd)
        except Exception as e:            # answer every command, so that the test never hangs
            out = {"error": f"{type(e).__name__}: {e}"}
        print(json.dumps(out), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
