"""Cost of the simulated controller manager at 1 kHz: the 6-DOF computed torque controller with
physics (issue 18 goals: p99 cycle ≤ 0.3 ms; the live node ≤ 25 % of a core).

    python bench/loop_bench.py [CONFIG] [-n CYCLES] [--live SECONDS] [--clock-rates 1000,200] [--clients 6]

1. In this process: one cycle = read + update + write (ControllerManager.cycle) + physics
   (SimHW.advance), timed per cycle on the wall clock and on this thread's CPU clock (which a busy
   machine cannot inflate by descheduling us).
2. The live node: a master of its own, ``controller_manager`` (SimHW, ``real_time_factor`` 1) with
   the joint_state_controller and the computed torque controller started by the spawner, and
   ``--clients`` idle rospy nodes on /use_sim_time (each subscribes to /clock, as every node of
   ``modbot up`` does); its CPU seconds per simulated second (from /proc) and the simulated time
   per wall second, for each /clock rate. The ``uptime`` load is printed with every figure.
Needs the workspace sourced (``source devel/setup.bash``).
"""
import argparse
import os
import socket
import subprocess
import sys
import tempfile
import time

import numpy as np
import yaml

from modbot_control.controller import ControllerContext
from modbot_control.manager import ControllerManager
from modbot_control.sim_hw import SimHW
from modbot_description import build_urdf, load_config

CLIENT = "import rospy; rospy.init_node('clock_client', anonymous=True); rospy.spin()"


def load():
    return ", ".join(f"{x:.2f}" for x in os.getloadavg())


def controllers(config):
    return {"joint_state_controller": {"type": "modbot_control/JointStateController", "publish_rate": 50},
            "ctc": {"type": "modbot_control/ComputedTorqueJointTrajectoryController", "joints": config.joint_names,
                    "omega_n": 30.0}}


def in_process(config_name, n):
    config = load_config(config_name)
    urdf = build_urdf(config)
    hw = SimHW(urdf)
    dt = 0.001
    cm = ControllerManager(hw, controllers(config).get, ControllerContext(urdf), period=dt)
    cm.cycle(hw.sim_time, dt)
    hw.advance(dt)
    cm.load("ctc")
    cm.switch(["ctc"], [])
    wall, cpu, physics = [], [], []
    for _ in range(n):
        t0, c0 = time.perf_counter(), time.thread_time()
        cm.cycle(hw.sim_time, dt)
        t1 = time.perf_counter()
        hw.advance(dt)
        t2, c2 = time.perf_counter(), time.thread_time()
        wall.append(t2 - t0)
        cpu.append(c2 - c0)
        physics.append(t2 - t1)
    hw.close()
    w, c, p = (np.array(x) * 1e3 for x in (wall, cpu, physics))
    print(f"loop bench: {config_name} ({len(config.joint_names)} joints), computed torque controller + physics, "
          f"{n} cycles in this process, load {load()}")
    print(f"  cycle incl. physics, CPU time:  median {np.median(c):.3f} ms, p99 {np.percentile(c, 99):.3f} ms "
          f"(goal p99 <= 0.3 ms: {'met' if np.percentile(c, 99) <= 0.3 else 'MISSED'}), mean {np.mean(c):.3f} ms "
          f"(= {100 * np.mean(c) / (dt * 1e3):.1f} % of a core at real time: the live node's floor)")
    print(f"  cycle incl. physics, wall time: median {np.median(w):.3f} ms, p99 {np.percentile(w, 99):.3f} ms "
          f"(physics alone: median {np.median(p):.3f} ms)")


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _cpu_seconds(pid):
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def live(config_name, seconds, clock_rate, clients):
    """CPU s per simulated s and simulated s per wall s of the controller manager node."""
    from modbot_bringup.launcher import Launcher, Master, Node
    config = load_config(config_name)
    env = dict(os.environ, ROS_MASTER_URI=f"http://127.0.0.1:{_free_port()}", ROS_IP="127.0.0.1")
    env.pop("ROS_HOSTNAME", None)
    tmp = tempfile.mkdtemp(prefix="loop_bench_")
    path = os.path.join(tmp, "controllers.yaml")
    with open(path, "w") as f:
        yaml.safe_dump(controllers(config), f)
    port = env["ROS_MASTER_URI"].rsplit(":", 1)[1]
    nodes = [Node("rosmaster", ["rosmaster", "--core", "-p", port], ready=Master.online),
             Node("use_sim_time", ["rosparam", "set", "/use_sim_time", "true"], oneshot=True),
             Node("controller_manager", ["rosrun", "modbot_control", "controller_manager", "_hardware:=sim",
                                         f"_config:={config_name}", f"_controllers:={path}",
                                         f"_clock_rate:={clock_rate:g}"],
                  ready=lambda m: m.has_service("/controller_manager/switch_controller")),
             Node("spawner", ["rosrun", "modbot_control", "spawner", "joint_state_controller", "ctc",
                              "__name:=spawner"], ready=lambda m: m.has_param("/spawner/started"))]
    nodes += [Node(f"client{k}", [sys.executable, "-c", CLIENT]) for k in range(clients)]
    launcher = Launcher(nodes, env, os.path.join(tmp, "logs"), report=lambda text: None)
    try:
        launcher.start()
        time.sleep(max(2.0, 0.2 * seconds))                  # start-up transients
        pid = launcher.started[2].process.pid
        s0 = _sim_time(env)
        c0, w0 = _cpu_seconds(pid), time.monotonic()
        time.sleep(seconds)
        s1 = _sim_time(env)
        c1, w1 = _cpu_seconds(pid), time.monotonic()
    finally:
        launcher.stop()
    return (c1 - c0) / (s1 - s0), (s1 - s0) / (w1 - w0)


def _sim_time(env):
    """The latest /clock (s), from a ``rostopic echo`` (this process is no ROS node)."""
    out = subprocess.run(["rostopic", "echo", "-n", "1", "/clock"], env=env, capture_output=True, text=True,
                         timeout=60).stdout
    value = {k.strip(): v for k, _, v in (line.partition(":") for line in out.splitlines())}
    return int(value["secs"]) + 1e-9 * int(value["nsecs"])


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("config", nargs="?", default="arm_6dof")
    ap.add_argument("-n", type=int, default=5000, help="cycles to time in this process")
    ap.add_argument("--live", type=float, default=20.0, help="seconds of wall time per live measurement (0: skip)")
    ap.add_argument("--clock-rates", default="1000,200", help="/clock rates (Hz) of the live measurements")
    ap.add_argument("--clients", type=int, default=6, help="idle /clock subscribers besides the spawner")
    args = ap.parse_args()
    in_process(args.config, args.n)
    if args.live <= 0:
        return 0
    for rate in (float(r) for r in args.clock_rates.split(",")):
        before = load()
        cpu, rtf = live(args.config, args.live, rate, args.clients)
        print(f"  live controller_manager, /clock at {rate:g} Hz, {args.clients} + 2 subscribers: "
              f"{100 * cpu:.1f} % of a core per simulated second (goal <= 25 %: {'met' if cpu <= 0.25 else 'MISSED'}), "
              f"{rtf:.2f} s simulated per s of wall time; load {before} before, {load()} after")
    return 0


if __name__ == "__main__":
    sys.exit(main())
