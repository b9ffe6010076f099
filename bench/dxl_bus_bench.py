"""Bus cycle of DynamixelHW through the emulated MX-64 chain (issue 5 benchmark).

One cycle = ``read`` (position + velocity + current/load of every servo: one GroupSyncRead on
Protocol 2.0; on 1.0 one READ per servo, or one BULK_READ with ``p1_read: bulk``) and ``write``
(one GroupSyncWrite of the goal velocities), at 1 Mbps with the wire time modelled (10 bits per
byte plus each servo's Return Delay Time). The emulator runs in its own process, as a real chain
runs on its own hardware. A pty has no USB latency: on an FTDI adapter add about 1 ms per round
trip with latency_timer = 1 ms (16 ms at the factory setting). Reply timeouts here assume a
50 ms latency timer, so that a loaded machine does not fail the start-up. The loop runs as fast
as it can for ``--seconds`` per case; the achieved rate is printed next to the wire-time bound of
the emulator's model.

    python bench/dxl_bus_bench.py [--seconds 3]

Goal (issue 5): ≥ 250 Hz with 6 servos on Protocol 2.0 at 1 Mbps and Return Delay Time 0
(ROBOTIS Manipulator-H: 125 Hz, OpenManipulator: 100 Hz; perf_anchors.md §6).
"""
import argparse
import os
import statistics
import subprocess
import sys
import time

from modbot_control.dxl import units as u
from modbot_control.dxl.control_table import MX64_P1, MX64_P2
from modbot_control.dxl.emulator import reply_times
from modbot_control.dxl.hw import DynamixelHW

BAUD = 1_000_000


def modelled_cycle(protocol, n, delay, p1_read):
    """Wire-time bound of one cycle (s) under the emulator's timing model."""
    if protocol == 2.0:
        _, length = MX64_P2.span("present_current", "present_position")
        read = reply_times(0.0, 14 + n, BAUD, [(delay, 11 + length, BAUD)] * n)[-1]
        write = u.wire_time(14 + n * 5, BAUD)
    else:
        _, length = MX64_P1.span("present_position", "present_load")
        if p1_read == "bulk":
            read = reply_times(0.0, 7 + 3 * n, BAUD, [(delay, 6 + length, BAUD)] * n)[-1]
        else:
            read = n * reply_times(0.0, 8, BAUD, [(delay, 6 + length, BAUD)])[-1]
        write = u.wire_time(8 + n * 5, BAUD)
    return read + write


def run_case(protocol, n, delay_us, seconds, p1_read):
    emulator = subprocess.Popen([sys.executable, "-m", "modbot_control.dxl.emulator", "--ids", f"1-{n}",
                                 "--protocol", str(protocol), "--baud", str(BAUD), "--return-delay-us", "500"],
                                stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        port = emulator.stdout.readline().strip()
        config = {"port": port, "baud": BAUD, "protocol": protocol, "latency_timer": 0.05,
                  "return_delay_time": delay_us * 1e-6, "p1_read": p1_read,
                  "joints": [{"name": f"joint{i}", "id": i, "mode": "velocity"} for i in range(1, n + 1)]}
        hw = DynamixelHW(config)
        hw.start()
        hw.do_switch({name: "velocity" for name in hw.joint_names}, {})
        for name in hw.joint_names:
            hw.joints[name].set_command("velocity", 0.5)
        cycles = []
        end = time.perf_counter() + seconds
        while True:
            t0 = time.perf_counter()
            if t0 > end:
                break
            hw.read(0.0, 0.004)
            hw.write(0.0, 0.004)
            cycles.append(time.perf_counter() - t0)
        d = hw.diagnostics()
        hw.close()
        moving = all(abs(hw.joints[name].velocity - 0.5) < 0.05 for name in hw.joint_names)
        return cycles, d, moving
    finally:
        emulator.send_signal(2)
        try:
            emulator.wait(5)
        except subprocess.TimeoutExpired:
            emulator.kill()
            emulator.wait()


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3.0, help="loop time per case (default 3 s)")
    args = parser.parse_args(argv)
    print(f"DynamixelHW bus cycle through the emulator, {BAUD} bps, {args.seconds:g} s per case "
          f"(load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs)")
    print(f"{'protocol':>13} {'servos':>6} {'ret. delay':>10} {'rate':>9} {'median':>9} {'p99':>9} "
          f"{'wire bound':>10} {'lost':>5} {'moving':>6}")
    for protocol, p1_read in ((2.0, "read"), (1.0, "read"), (1.0, "bulk")):
        for n in (3, 6):
            for delay_us in (0, 500):
                cycles, d, moving = run_case(protocol, n, delay_us, args.seconds, p1_read)
                cycles.sort()
                bound = modelled_cycle(protocol, n, delay_us * 1e-6, p1_read)
                name = f"{protocol:.1f}" + (f" {p1_read}" if protocol == 1.0 else " sync")
                print(f"{name:>13} {n:6d} {delay_us:7d} µs {len(cycles) / sum(cycles):6.0f} Hz "
                      f"{statistics.median(cycles) * 1e3:6.2f} ms {cycles[int(0.99 * len(cycles))] * 1e3:6.2f} ms "
                      f"{1 / bound:7.0f} Hz {d['lost'] + d['corrupt']:5d} {'yes' if moving else 'NO':>6}")
    print("rate = cycles / loop time; wire bound = 1 / (modelled bus time of one read + write).")
    return 0


if __name__ == "__main__":
    sys.exit(main())
