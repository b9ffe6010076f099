"""The program runner's logic, on an in-process backend that records what it is asked to do
(a double of the MotionBackend interface; the planner and gripper come in the live-graph tests)."""
import threading
import time

import pytest

from modbot_program import (BackendError, DryRunBackend, MotionBackend, NothingGripped, Point, Pose, ProgramError,
                               Runner, parse_program)

J = ("joint1", "joint2", "joint3")
POINTS = {n: Point(n, J, (i * 0.1, 0.0, 0.0), Pose("tcp", (0.3, 0.0, 0.1 * i)))
          for i, n in enumerate(["P1", "P2", "P3", "Home", "Pick", "Place"])}


class Recorder(MotionBackend):
    """Records calls; a motion, grip or wait takes ``duration`` s unless the runner cancels it."""

    def __init__(self, duration=0.0, fail=None, empty=False):
        self.calls = []
        self.duration = duration
        self.fail = fail or (lambda call: None)       # call -> error message or None
        self.empty = empty                             # GRIP CLOSE meets nothing
        self.cv = threading.Condition()
        self.cancel = None
        self.prepared = None
        self.waited = []                               # what each wait returned

    def _record(self, call, cancel):
        self.cancel = cancel
        with self.cv:
            duration = self.duration                   # as it was when the call began
            self.calls.append(call)
            self.cv.notify_all()
        message = self.fail(call)
        if message:
            raise BackendError(message)
        cancel.wait(duration)

    def prepare(self, program):
        self.prepared = program

    def ptp(self, point, velocity, cancel):
        self._record(("ptp", point.name, velocity), cancel)

    def lin(self, point, velocity, cancel):
        self._record(("lin", point.name, velocity), cancel)

    def grip(self, command, cancel):
        self._record(("grip", command), cancel)
        if command == "CLOSE" and self.empty:
            raise NothingGripped("nothing gripped: the fingers closed fully (0.0 mm)")

    def wait(self, seconds, cancel):
        self.cancel = cancel
        with self.cv:
            self.calls.append(("wait", seconds))
            self.cv.notify_all()
        t0 = time.monotonic()
        cancel.wait(seconds)
        waited = min(time.monotonic() - t0, seconds)
        self.waited.append(waited)
        return waited

    def stop(self):
        with self.cv:
            self.calls.append(("stop", self.cancel is None or self.cancel.is_set()))
            self.cv.notify_all()

    def wait_for(self, predicate, timeout=5.0):
        with self.cv:
            assert self.cv.wait_for(lambda: predicate(self.calls), timeout), self.calls

    def moves(self):
        return [c for c in self.calls if c[0] != "stop"]


def until(predicate, timeout=5.0):
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.005)


def runner(text, backend, **callbacks):
    return Runner(parse_program(text, POINTS), backend, **callbacks)


# --- order, expansion, reporting --------------------------------------------------------------
def test_calls_in_program_order_with_their_velocities():
    b = Recorder()
    r = runner("PTP P1 P2 VEL 30;\nLIN P3;\nGRIP OPEN;\nWAIT 0.01;\nGRIP CLOSE;\nPTP Home;", b)
    result = r.run()
    assert result.ok and result.status == "finished" and (result.done, result.total) == (7, 7)
    assert b.calls == [("ptp", "P1", 30.0), ("ptp", "P2", 30.0), ("lin", "P3", 20.0), ("grip", "OPEN"),
                       ("wait", 0.01), ("grip", "CLOSE"), ("ptp", "Home", 50.0)]
    assert b.prepared is r.program


def test_repeat_blocks_expand_in_order_and_report_lines_and_progress():
    b = Recorder()
    lines, progress, states = [], [], []
    r = runner("PTP Home;\nREPEAT 2\n  PTP Pick;\n  REPEAT 2\n    GRIP CLOSE;\n  END;\n  LIN Place VEL 5;\nEND;\nPTP Home;",
               b, on_line=lambda l, c: lines.append((l, c)), on_progress=lambda d, t: progress.append((d, t)),
               on_state=states.append)
    assert r.run().ok
    one_pass = [("ptp", "Pick", 50.0), ("grip", "CLOSE"), ("grip", "CLOSE"), ("lin", "Place", 5.0)]
    assert b.calls == [("ptp", "Home", 50.0)] + one_pass * 2 + [("ptp", "Home", 50.0)]
    assert lines == [(1, 5)] + [(3, 7), (5, 5), (5, 5), (7, 7)] * 2 + [(9, 5)]
    assert progress == [(k, 10) for k in range(11)]
    assert states == ["running", "finished"]
    assert any("REPEAT of line 2: pass 2 of 2, REPEAT of line 4: pass 1 of 2" in text for _, text in r.log)


def test_the_log_names_each_step_and_the_end():
    logs = []
    r = runner("PTP P1 VEL 50;\nWAIT 0;", Recorder(), on_log=logs.append)
    r.run()
    assert logs == ["start: 2 steps", "line 1, column 5: PTP P1 VEL 50 %", "line 2, column 1: WAIT 0 s",
                    "finished: 2 steps"]
    assert [t for _, t in r.log] == logs


def test_an_empty_program_finishes_without_moving():
    b = Recorder()
    assert runner("# nothing\n", b).run().ok
    assert b.calls == []


def test_a_program_with_an_error_never_reaches_a_runner():
    b = Recorder()
    with pytest.raises(ProgramError, match="line 2, column 5"):
        runner("PTP P1;\nPTP ;", b)
    assert b.calls == []


def test_a_program_parsed_without_points_cannot_run():
    with pytest.raises(ProgramError, match="without a point store"):
        Runner(parse_program("PTP P1;"), Recorder())
    with pytest.raises(TypeError):
        Runner("PTP P1;", Recorder())


def test_a_runner_runs_once():
    r = runner("WAIT 0;", Recorder())
    r.run()
    with pytest.raises(ProgramError, match="already run"):
        r.run()
    with pytest.raises(ProgramError, match="already run"):
        r.start()


# --- failures ---------------------------------------------------------------------------------
def test_a_backend_failure_stops_the_program_naming_the_line():
    b = Recorder(fail=lambda call: "no IK for the goal" if call == ("lin", "P2", 20.0) else None)
    states = []
    r = runner("PTP P1;\nREPEAT 3\n  LIN P3\n      P2;\nEND;\nPTP Home;", b, on_state=states.append)
    result = r.run()
    assert result.status == "failed" and not result.ok
    assert (result.line, result.column) == (4, 7)
    assert result.message == "line 4, column 7: LIN P2 VEL 20 % failed: no IK for the goal"
    assert b.moves() == [("ptp", "P1", 50.0), ("lin", "P3", 20.0), ("lin", "P2", 20.0)]   # nothing after it
    assert b.calls[-1][0] == "stop"                   # and the arm is told to hold
    assert (result.done, result.total) == (2, 8)
    assert states == ["running", "failed"]
    assert r.log[-1][1] == result.message


def test_grip_close_on_nothing_fails_unless_nocheck():
    b = Recorder(empty=True)
    result = runner("GRIP OPEN;\nGRIP CLOSE;\nPTP P1;", b).run()
    assert result.status == "failed"
    assert result.message == "line 2, column 1: GRIP CLOSE failed: nothing gripped: the fingers closed fully (0.0 mm)"
    assert b.moves() == [("grip", "OPEN"), ("grip", "CLOSE")]

    b = Recorder(empty=True)
    r = runner("GRIP CLOSE NOCHECK;\nPTP P1;", b)
    assert r.run().ok
    assert b.moves() == [("grip", "CLOSE"), ("ptp", "P1", 50.0)]
    assert any("warning: nothing gripped" in t and "NOCHECK" in t for _, t in r.log)


def test_a_failing_prepare_moves_nothing():
    class NoGripper(Recorder):
        def prepare(self, program):
            raise BackendError("no gripper action server at /gripper/gripper_action")
    b = NoGripper()
    result = runner("PTP P1;\nGRIP OPEN;", b).run()
    assert result.status == "failed" and result.line == 0
    assert result.message == "failed before the first step: no gripper action server at /gripper/gripper_action"
    assert b.moves() == []


def test_an_unexpected_backend_exception_fails_the_run_and_halts():
    class Buggy(Recorder):
        def ptp(self, point, velocity, cancel):
            raise KeyError("joint9")
    b = Buggy()
    result = runner("PTP P1;", b).run()
    assert result.status == "failed" and "KeyError" in result.message and "line 1, column 5" in result.message
    assert b.calls == [("stop", True)]


def test_a_raising_callback_does_not_break_the_run():
    def bad(*args):
        raise RuntimeError("panel bug")
    b = Recorder()
    assert runner("PTP P1 P2;", b, on_line=bad, on_progress=bad, on_log=bad, on_state=bad).run().ok
    assert len(b.moves()) == 2


# --- pause, resume, stop, step ----------------------------------------------------------------
def test_pause_halts_the_motion_and_resume_redoes_it_then_goes_on():
    b = Recorder(duration=0.3)
    states = []
    r = runner("PTP P1 P2 P3;", b, on_state=states.append)
    r.start()
    b.wait_for(lambda calls: len(calls) == 2)                 # moving to P2
    assert r.pause()
    until(lambda: r.state == "paused")
    assert b.calls[-1] == ("stop", True)                      # halted (the cancel was set first)
    n = len(b.calls)
    time.sleep(0.4)
    assert len(b.calls) == n                                  # nothing moves while paused
    r.resume()
    result = r.wait(5)
    assert result.ok
    assert b.moves() == [("ptp", "P1", 50.0), ("ptp", "P2", 50.0), ("ptp", "P2", 50.0), ("ptp", "P3", 50.0)]
    assert states == ["running", "paused", "running", "finished"]
    assert (result.done, result.total) == (3, 3)
    assert any(t == "paused at line 1, column 8: the arm holds its position" for _, t in r.log)


def test_a_paused_wait_waits_only_the_rest():
    b = Recorder()
    r = runner("WAIT 0.4;", b)
    r.start()
    b.wait_for(lambda calls: calls == [("wait", 0.4)])
    time.sleep(0.2)
    r.pause()
    until(lambda: r.state == "paused")
    time.sleep(0.3)
    r.resume()
    assert r.wait(5).ok
    (_, first), (_, rest) = [c for c in b.calls if c[0] == "wait"]
    assert first == 0.4 and 0.0 < rest < 0.4
    assert rest == pytest.approx(0.4 - b.waited[0], abs=1e-12)   # exactly what the first wait left
    assert sum(b.waited) == pytest.approx(0.4, abs=1e-12)


def test_stop_halts_the_arm_and_ends_the_run():
    b = Recorder(duration=0.05)
    r = runner("PTP P1;\nPTP P2;\nPTP P3;", b)
    r.start()
    b.wait_for(lambda calls: len(calls) == 1)
    b.duration = 5.0
    b.wait_for(lambda calls: len(calls) == 2)
    t0 = time.monotonic()
    r.stop()
    result = r.wait(5)
    assert time.monotonic() - t0 < 2.5                        # the 5 s backend call returned at once
    assert result.status == "stopped" and (result.line, result.column) == (2, 5)
    assert result.message == "stopped at line 2, column 5: the arm holds its position"
    assert b.moves() == [("ptp", "P1", 50.0), ("ptp", "P2", 50.0)]
    assert ("stop", True) in b.calls
    assert result.done == 1
    r.stop()                                                  # stopping a finished run does nothing
    assert r.state == "stopped"


def test_stop_while_paused_moves_nothing_more():
    b = Recorder(duration=0.3)
    r = runner("PTP P1 P2;", b)
    r.start()
    b.wait_for(lambda calls: len(calls) == 1)
    r.pause()
    until(lambda: r.state == "paused")
    r.stop()
    assert r.wait(5).status == "stopped"
    assert b.moves() == [("ptp", "P1", 50.0)]


def test_stop_before_start():
    b = Recorder()
    r = runner("PTP P1;", b)
    r.stop()
    assert r.run().status == "stopped"
    assert b.moves() == []


def test_single_step():
    b = Recorder()
    lines = []
    r = runner("PTP P1;\nREPEAT 2 GRIP OPEN; END;\nPTP P2;", b, on_line=lambda l, c: lines.append(l))
    r.step()                                                  # from idle: one step, then paused
    until(lambda: r.state == "paused")
    assert b.moves() == [("ptp", "P1", 50.0)]
    time.sleep(0.1)
    assert b.moves() == [("ptp", "P1", 50.0)]
    r.step()
    b.wait_for(lambda calls: len(calls) == 2)
    until(lambda: r.state == "paused" and r.done == 2)
    assert b.moves() == [("ptp", "P1", 50.0), ("grip", "OPEN")]
    r.resume()                                                # leaves single-step mode
    assert r.wait(5).ok
    assert b.moves() == [("ptp", "P1", 50.0), ("grip", "OPEN"), ("grip", "OPEN"), ("ptp", "P2", 50.0)]
    assert lines == [1, 2, 2, 3]
    assert not any(c[0] == "stop" for c in b.calls)           # stepping does not halt anything


def test_step_while_running_pauses_after_the_current_step():
    b = Recorder(duration=0.2)
    r = runner("PTP P1 P2 P3;", b)
    r.start()
    b.wait_for(lambda calls: len(calls) == 1)
    r.step()
    until(lambda: r.state == "paused")
    assert b.moves() == [("ptp", "P1", 50.0)]                 # the step in progress was finished
    r.resume()
    assert r.wait(5).ok and len(b.moves()) == 3


def test_pause_when_not_running_does_nothing():
    r = runner("PTP P1;", Recorder())
    assert r.pause() is False
    r.run()
    assert r.pause() is False


def test_the_dry_run_backend_records_and_takes_no_time():
    b = DryRunBackend()
    t0 = time.monotonic()
    assert runner("REPEAT 3 PTP P1; WAIT 10; END;", b).run().ok
    assert time.monotonic() - t0 < 10.0                       # not even one of the 10 s waits
    assert b.calls == [("ptp", "P1", 50.0), ("wait", 10.0)] * 3
