"""The real GripperDriver against the firmware emulator on a pty: motion, grips and faults."""
import os
import signal
import subprocess
import sys
import time

import pytest

from modbot_gripper import GripperDriver, GripperError
from modbot_gripper import firmware as fw
from modbot_gripper import protocol as p
from modbot_gripper.emulator import Emulator, gripper_kinematics, main

KIN = gripper_kinematics()
NODE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "src", "modbot_gripper",
                    "nodes", "emulator")


def wait_until(driver, done, timeout=3.0):
    """Poll the gripper until ``done(state)``; return every state seen (the last one satisfies it)."""
    deadline = time.monotonic() + timeout
    seen = [driver.read_state()]
    while not done(seen[-1]):
        assert time.monotonic() < deadline, f"gripper did not get there: {seen[-1]}"
        seen.append(driver.read_state())
    return seen


def settle(driver):
    return wait_until(driver, lambda s: not s.moving)[-1]


@pytest.fixture(scope="module")
def rig():
    """One emulator whose servo is at 60 deg at power-up, and a driver that opened it."""
    with Emulator(seed=1, start_deg=60.0) as emulator:
        started = time.monotonic()
        with GripperDriver(emulator.port) as driver:
            yield emulator, driver, time.monotonic() - started


@pytest.fixture
def quick():
    """A fresh emulator that answers 0.15 s after power-up (enough for an init move from 45 deg)."""
    with Emulator(seed=2, init_settle_s=0.15) as emulator:
        yield emulator


def test_the_handshake_waits_for_the_init_move_and_then_the_state_is_true(rig):
    emulator, driver, open_time = rig
    assert open_time >= fw.INIT_SETTLE_MS / 1000.0 - 0.05     # PINGs were retried through the settle
    assert driver.info == p.Info(p.PROTOCOL_VERSION, fw.FIRMWARE_VERSION, fw.SLEW_DEG_S, fw.INIT_DEG, fw.HOME_DEG)
    state = driver.read_state()
    assert state.commanded_deg == state.angle_deg == fw.INIT_DEG and state.at_target
    assert emulator.physical_angle_deg == fw.INIT_DEG        # the servo left 60 deg during the init move


def test_a_command_slews_to_the_angle_at_the_documented_rate(rig):
    emulator, driver, _ = rig
    ack = driver.command(90.0, current_threshold_a=0.8)
    assert ack.commanded_deg == 90.0 and ack.moving and ack.threshold_a == 0.8
    seen = wait_until(driver, lambda s: s.at_target)
    mid = [s for s in seen if 10.0 <= s.angle_deg <= 80.0]
    rate = (mid[-1].angle_deg - mid[0].angle_deg) / (mid[-1].stamp - mid[0].stamp)
    assert rate == pytest.approx(fw.SLEW_DEG_S, rel=0.4)          # wall-clock reads on a shared machine
    assert all(b.angle_deg >= a.angle_deg for a, b in zip(seen, seen[1:]))
    assert seen[-1].angle_deg == 90.0 and emulator.physical_angle_deg == pytest.approx(90.0)


def test_home_drives_to_the_home_angle(rig):
    emulator, driver, _ = rig
    driver.command(120.0)
    settle(driver)
    ack = driver.home()
    assert ack.commanded_deg == fw.HOME_DEG and ack.moving
    final = settle(driver)
    assert final.at_target and final.angle_deg == fw.HOME_DEG and emulator.physical_angle_deg == fw.HOME_DEG


def test_closing_with_no_object_reaches_180_deg_with_low_current(rig):
    emulator, driver, _ = rig
    driver.command(180.0, current_threshold_a=0.5)
    final = settle(driver)
    assert final.at_target and not final.stalled and final.angle_deg == 180.0
    time.sleep(0.05)                                          # the last tick's motion current is gone
    assert abs(driver.read_state().current_a) < 0.1
    assert KIN.opening(emulator.physical_angle_deg) == pytest.approx(0.0, abs=1e-9)
    driver.home()
    settle(driver)


def test_closing_on_a_20_mm_object_stops_on_it_and_holds_the_current_at_the_threshold(rig):
    emulator, driver, _ = rig
    contact = KIN.servo_for_opening(0.020)                    # about 114 deg
    emulator.set_object(0.020)
    try:
        driver.command(180.0, current_threshold_a=0.5)
        final = settle(driver)
        assert final.stalled and not final.at_target
        assert contact <= final.angle_deg < contact + 8.0     # set-point a few degrees into the object
        assert final.commanded_deg == final.angle_deg         # the motion is held, not 180 deg
        assert 0.5 - fw.HOLD_BAND_MA / 1000 - 0.03 <= final.current_a <= 0.53   # the hold regulates to 0.5 A
        assert emulator.physical_angle_deg == pytest.approx(contact)
        assert KIN.opening(emulator.physical_angle_deg) == pytest.approx(0.020, abs=1e-6)
        driver.command(0.0)                                    # and it lets go again
        assert settle(driver).at_target and emulator.physical_angle_deg == 0.0
    finally:
        emulator.set_object(None)


def test_a_silent_gripper_is_a_timeout_error_naming_the_missing_reply(quick):
    with GripperDriver(quick.port, timeout=0.1) as driver:
        quick.stop_answering(True)
        started = time.monotonic()
        with pytest.raises(GripperError, match=r"no STATE reply to READ from the gripper on "
                                               + quick.port + r" within 0.1 s \(3 attempts\)"):
            driver.read_state()
        assert time.monotonic() - started >= 0.29                     # it waited for each attempt
        quick.stop_answering(False)
        assert driver.read_state().at_target                  # the link recovers by itself


def test_open_fails_clearly_when_nothing_answers_or_the_port_is_missing(quick):
    quick.stop_answering(True)
    with pytest.raises(GripperError, match=r"no INFO reply to PING from the gripper on .* within 0.3 s"):
        GripperDriver(quick.port, timeout=0.1, boot_timeout=0.3).open()
    with pytest.raises(GripperError, match=r"cannot open gripper port /dev/ttyACM_missing: .*No such file"):
        GripperDriver("/dev/ttyACM_missing").open()


def test_a_pulled_cable_is_a_gripper_error_and_a_replug_boots_the_firmware_again(quick):
    driver = GripperDriver(quick.port)
    driver.open()
    driver.command(45.0)
    settle(driver)
    old_port = quick.port
    quick.disconnect()
    with pytest.raises(GripperError, match=f"gripper port {old_port} failed .*unplugged"):
        driver.read_state()
    with pytest.raises(GripperError, match="not open"):
        driver.read_state()
    restarted = time.monotonic()
    new_port = quick.reconnect()
    assert new_port == quick.port and os.path.exists(new_port)
    assert quick.physical_angle_deg == pytest.approx(45.0)      # the servo has its own supply
    with GripperDriver(new_port) as again:
        state = again.read_state()
        assert state.commanded_deg == state.angle_deg == fw.INIT_DEG   # a restarted UNO redid its init
        assert state.uptime_s <= time.monotonic() - restarted      # counted from the restart
        assert quick.physical_angle_deg == fw.INIT_DEG


def test_corrupted_replies_are_retried_and_never_decoded_wrong(quick):
    with GripperDriver(quick.port, timeout=0.05, retries=3) as driver:
        driver.command(45.0, current_threshold_a=0.6)
        settle(driver)
        time.sleep(0.05)
        quick.corrupt(0.3)
        good, errors = [], []
        for _ in range(40):
            try:
                good.append(driver.read_state())
            except GripperError as e:
                errors.append(str(e))
        quick.corrupt(0.0)
    assert len(good) >= 30
    assert all((s.commanded_deg, s.angle_deg, s.threshold_a, s.at_target) == (45.0, 45.0, 0.6, True)
               and abs(s.current_a) < 0.1 for s in good)
    assert all("no STATE reply to READ" in e for e in errors)
    assert driver.decoder.bad_checksums + driver.decoder.discarded_bytes > 0     # it was really corrupted


def test_a_refused_request_fails_at_once_without_retries(quick):
    class Bogus(p.Read):
        TYPE = 0x09                       # a request type the firmware does not know

    with GripperDriver(quick.port, timeout=5.0, retries=5) as driver:
        started = time.monotonic()
        with pytest.raises(GripperError, match="refused .*unknown request type"):
            driver._request(Bogus())
        assert time.monotonic() - started < 2.5                       # not one 5 s reply timeout


def test_the_emulator_command_line_refuses_an_object_wider_than_the_gripper(capsys):
    assert main(["--object-width", "0.1", "--init-settle", "0"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("emulator: object width: opening 0.1 m outside") and err.count("\n") == 1


def test_the_node_prints_its_port_serves_and_stops_on_sigterm():
    proc = subprocess.Popen([sys.executable, NODE, "--init-settle", "0.05", "--object-width", "0.03",
                             "--seed", "4", "__name:=gripper_emulator"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        port = proc.stdout.readline().strip()
        assert port.startswith("/dev/pts/")
        with GripperDriver(port) as driver:
            driver.command(180.0, current_threshold_a=0.5)
            final = settle(driver)
            assert final.stalled and final.angle_deg < KIN.servo_for_opening(0.03) + 8.0
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(5) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
