"""``modbot demo``: the thesis' pick-and-place (§7.1.7) on the whole node graph, in simulation.

Starts the graph of ``modbot up --gripper sim --controller computed_torque_controller`` on a
master of its own (a free loopback port, so it never meets another robot's graph) plus ``rosbag
record`` of the joint states, the controller's state, the gripper's results and its simulated
servo's states (``/gripper_controller/state``: set-point, load, stop); builds the cell
(demo_cell.py) and teaches its points into a point store; runs the pick-and-place program once per
cycle through the headless program runner, the object re-fed at A each cycle with a seeded feed
error; prints the report (demo_report.py) and writes into ``--output``: report.txt, report.json,
place_scatter.png, tracking.png, demo.bag, points.db, pick_and_place.prog and the nodes' logs.
Then it stops every process it started, by PID. Exit status 1 when a cycle failed or a goal was
missed, 2 on a user error.
"""
import json
import os
import signal
import socket
import sys
import time
from argparse import Namespace

from modbot_bringup.commands_up import CONTROLLERS, add_ready_timeout, check_ready_timeout, graph, writable_directory
from modbot_bringup.demo_cell import JOINTS, PROGRAM
from modbot_bringup.launcher import LaunchError, Launcher, Node, loopback_env

CONTROLLER = "computed_torque_controller"
RECORDER = "/modbot_demo_record"


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _nodes(output):
    args = Namespace(config="thesis_3dof", hw="sim", port=None, gripper="sim", controllers=CONTROLLERS,
                     controller=CONTROLLER, points=os.path.join(output, "points.db"), panel=False, rviz=False)
    _, nodes = graph(args, master_running=False)
    topics = ["/joint_states", f"/{CONTROLLER}/state", f"/{CONTROLLER}/follow_joint_trajectory/result",
              "/gripper/gripper_action/result", "/gripper_controller/state", "/clock"]
    nodes.append(Node("rosbag_record", ["rosbag", "record", "-O", os.path.join(output, "demo.bag"),
                                        f"__name:={RECORDER.lstrip('/')}", *topics],
                      ready=lambda m: m.has_node(RECORDER)))
    return nodes


def cmd_demo(args):
    from modbot_bringup import demo_report
    if args.cycles < 2:
        raise ValueError(f"--cycles must be at least 2 (repeatability needs two placements), got {args.cycles}")
    if not (0 <= args.feed_error <= 0.005):
        raise ValueError(f"--feed-error must be from 0 to 0.005 m (the nest catches ±5 mm), got {args.feed_error}")
    check_ready_timeout(args.ready_timeout)
    output = writable_directory(args.output, "--output")
    with open(os.path.join(output, "pick_and_place.prog"), "w") as f:
        f.write(PROGRAM)
    uri = f"http://127.0.0.1:{_free_port()}"
    os.environ.update(ROS_MASTER_URI=uri, ROS_IP="127.0.0.1", ROS_LOG_DIR=os.path.join(output, "logs", "ros"))
    os.environ.pop("ROS_HOSTNAME", None)
    t0 = time.monotonic()

    def log(text):
        print(f"[{time.monotonic() - t0:6.1f} s] {text}", flush=True)

    launcher = Launcher(_nodes(output), loopback_env(os.environ), os.path.join(output, "logs"),
                        ready_timeout=args.ready_timeout)
    previous = {s: signal.signal(s, _interrupt) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    log(f"modbot demo: thesis_3dof in simulation with the gripper and the {CONTROLLER}, master {uri}, "
        f"{args.cycles} cycles, feed error ±{args.feed_error * 1e3:g} mm (seed {args.seed})")
    try:
        launcher.start()
        from modbot_bringup.demo_ros import DemoError, run_demo
        try:
            cell, cycles = run_demo(CONTROLLER, os.path.join(output, "points.db"), args.cycles, args.seed,
                                    args.feed_error, log)
        except DemoError as e:
            raise LaunchError(f"{e} (the nodes' logs are in {os.path.join(output, 'logs')})") from None
    except LaunchError as e:
        print(f"modbot demo: {e}", file=sys.stderr)
        raise SystemExit(1)
    except KeyboardInterrupt:
        print("modbot demo: interrupted; stopping the graph", file=sys.stderr)
        raise SystemExit(130)
    finally:
        launcher.stop()
        for s, handler in previous.items():
            signal.signal(s, handler)
    summary = demo_report.summarize(cycles, cell.place, JOINTS)
    summary.update(pids=[n.process.pid for n in launcher.started], wall_time=time.monotonic() - t0,
                   seed=args.seed, feed_error=args.feed_error)
    text = demo_report.format_report(summary, cycles)
    plots = demo_report.plot(summary, cycles, output)
    with open(os.path.join(output, "report.txt"), "w") as f:
        f.write(text + "\n")
    with open(os.path.join(output, "report.json"), "w") as f:
        json.dump({"summary": summary, "cycles": cycles}, f, indent=1)
    print(text)
    print(f"wrote {', '.join(os.path.basename(p) for p in plots)}, report.txt, report.json, demo.bag into {output} "
          f"({summary['wall_time']:.0f} s)")
    if not all(met for _, _, met in summary["goals"].values()) or len(cycles) < args.cycles:
        raise SystemExit(1)


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def register(sub):
    p = sub.add_parser("demo", help="the thesis' pick-and-place on the whole node graph, in simulation")
    p.add_argument("--cycles", type=int, default=20, help="pick-and-place cycles (default 20, as in §7.1.7)")
    p.add_argument("--seed", type=int, default=0, help="seed of the feed errors (default 0)")
    p.add_argument("--feed-error", type=float, default=0.001, metavar="M",
                   help="the object is fed at A within ± this many metres in x and y (default 0.001)")
    p.add_argument("--output", default="demo-output", help="directory for the report, plots, bag (default demo-output)")
    add_ready_timeout(p)
    p.set_defaults(func=cmd_demo)
