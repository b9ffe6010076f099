"""The panel's widgets without ROS: a fake robot behind the RobotInterface, Qt offscreen.

What the panel itself decides: the jog target (step on the set-point, the other joints held),
one step per click and repeats while held, refusals shown, teach / rename / delete / go to,
and the program controls (errors stop a run before it starts; a run highlights its lines).
"""
import math
import os
import time

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

import pytest  # noqa: E402
from python_qt_binding.QtCore import Qt  # noqa: E402
from python_qt_binding.QtTest import QTest  # noqa: E402
from python_qt_binding.QtWidgets import QApplication  # noqa: E402

from modbot_program import DryRunBackend, PointStore, Pose  # noqa: E402
from modbot_program.runner import BackendError, MotionBackend  # noqa: E402
from modbot_rviz_panel.panel import PanelWidget, Refused, RobotInterface, jogged_pose, next_point_name  # noqa: E402

J = ("joint1", "joint2", "joint3")


class WaitingBackend(DryRunBackend):
    """Records like DryRunBackend, but a WAIT takes its time."""

    def wait(self, seconds, cancel):
        self.calls.append(("wait", seconds))
        return MotionBackend.wait(self, seconds, cancel)


class FakeRobot(RobotInterface):
    """Moves instantly (after ``step_time``); refuses targets beyond ±limit like the planner."""
    joint_names = J
    lower, upper = (-1.0,) * 3, (1.0,) * 3
    tip_link = "tcp"

    def __init__(self, step_time=0.0):
        self.q = [0.0, 0.0, 0.0]
        self.setpoint = [0.0, 0.0, 0.0]
        self.hold = None
        self.calls = []
        self.halts = 0
        self.step_time = step_time
        self.fail = None
        self.backend = WaitingBackend()

    def positions(self):
        return list(self.q)

    def jog_reference(self):
        return list(self.setpoint)

    def hold_positions(self):
        return list(self.hold) if self.hold is not None else list(self.q)

    def tip_pose(self, q):
        return Pose("tcp", (0.3 + q[0], q[1], 0.4 + q[2]))

    def move_joints(self, target, speed, cancel):
        self.calls.append(("joints", list(target), speed))
        bad = [f"{j} = {v:.4f} rad not in [-1.0000, 1.0000]" for j, v in zip(J, target) if abs(v) > 1.0]
        if bad:
            raise Refused("goal is outside the joint limits: " + "; ".join(bad))
        if self.fail:
            raise BackendError(self.fail)
        if cancel.wait(self.step_time):
            return None
        self.q, self.setpoint = list(target), list(target)
        return "PTP to the joint goal: straight joint-space line"

    def move_pose(self, pose, speed, cancel):
        self.calls.append(("pose", pose, speed))
        return "PTP to the pose goal"

    def solve_ik(self, pose):
        x, y, z = pose.position
        return [x - 0.3, y, z - 0.4]

    def halt(self):
        self.halts += 1

    def motion_backend(self):
        return self.backend


@pytest.fixture(scope="module")
def app():
    return QApplication.instance() or QApplication([])


@pytest.fixture
def panel(app):
    made = []

    def make(robot=None):
        robot = robot or FakeRobot()
        p = PanelWidget(robot, PointStore(":memory:"))
        p.confirm = lambda question: True
        p.show()
        made.append(p)
        return p
    yield make
    for p in made:
        p.close()


def pump(app, cond, timeout=5.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        app.processEvents()
        if cond():
            return True
        time.sleep(0.005)
    return False


def click(app, p, button):
    QTest.mouseClick(button, Qt.LeftButton)
    assert pump(app, lambda: not p.busy)
    app.processEvents()


def test_a_click_is_one_step_on_the_set_point_and_the_other_joints_are_held(app, panel):
    robot = FakeRobot()
    robot.q, robot.setpoint = [0.1, 0.2, 0.3], [0.1, 0.21, 0.3]      # joint 2 rests 0.01 rad off its set-point
    robot.hold = [0.1, 0.2, 0.3]
    p = panel(robot)
    p.step_box.setValue(5.0)
    p.speed_box.setValue(30.0)
    click(app, p, p.jog_buttons[("joint2", +1)])
    assert robot.calls == [("joints", [0.1, pytest.approx(0.21 + math.radians(5.0)), 0.3], 30.0)]
    assert p.motion_label.text().startswith("jog joint2 +: 1 step of 5°")
    p._tick()
    assert p.joint_labels[1].text().strip() == f"{math.degrees(0.21 + math.radians(5)):.2f}"


def test_a_refusal_shows_the_planners_reason_and_nothing_else_is_tried(app, panel):
    robot = FakeRobot()
    robot.q = robot.setpoint = [0.95, 0.0, 0.0]
    p = panel(robot)
    click(app, p, p.jog_buttons[("joint1", +1)])
    assert len(robot.calls) == 1 and robot.q == [0.95, 0.0, 0.0]
    assert p.motion_label.text() == ("jog joint1 + refused: goal is outside the joint limits: "
                                     f"joint1 = {0.95 + math.radians(5):.4f} rad not in [-1.0000, 1.0000]")
    assert "c62828" in p.motion_label.styleSheet()                  # in red
    robot.q = robot.setpoint = [0.0, 0.0, 0.0]
    robot.fail = "the controller aborted: PATH_TOLERANCE_VIOLATED"
    pump(app, lambda: False, 0.5)                                   # not a double click
    click(app, p, p.jog_buttons[("joint1", +1)])
    assert p.motion_label.text() == "jog joint1 + failed: the controller aborted: PATH_TOLERANCE_VIOLATED"


def test_holding_repeats_until_the_release_which_halts_the_arm(app, panel):
    robot = FakeRobot(step_time=0.1)
    p = panel(robot)
    p.step_box.setValue(1.0)
    button = p.jog_buttons[("joint3", -1)]
    QTest.mousePress(button, Qt.LeftButton)
    pump(app, lambda: False, 0.8)
    QTest.mouseRelease(button, Qt.LeftButton)
    assert pump(app, lambda: not p.busy)
    app.processEvents()
    assert len(robot.calls) >= 4 and robot.halts == 1               # several steps; the release halted
    assert robot.q[2] == pytest.approx(-math.radians(1.0) * (len(robot.calls) - 1))   # the last one cut short
    assert "halted after" in p.motion_label.text()


def test_a_quick_click_never_repeats_even_when_the_step_is_quicker_than_the_click(app, panel):
    robot = FakeRobot(step_time=0.0)
    p = panel(robot)
    button = p.jog_buttons[("joint1", -1)]
    QTest.mousePress(button, Qt.LeftButton)
    pump(app, lambda: False, 0.15)                                   # shorter than HOLD_DELAY
    QTest.mouseRelease(button, Qt.LeftButton)
    assert pump(app, lambda: not p.busy)
    assert len(robot.calls) == 1 and robot.halts == 0


def test_cartesian_jog_moves_the_tip_of_the_set_point_along_a_base_axis(app, panel):
    robot = FakeRobot()
    p = panel(robot)
    p.linear_step_box.setValue(20.0)
    assert not p.cartesian_buttons[("roll", +1)].isEnabled()       # 3 joints: no orientation jog
    click(app, p, p.cartesian_buttons[("z", -1)])
    kind, pose, _ = robot.calls[0]
    assert kind == "pose" and pose.position == pytest.approx((0.3, 0.0, 0.38))


def test_teach_rename_delete_and_go_to(app, panel):
    robot = FakeRobot()
    robot.q = robot.setpoint = [0.1, -0.2, 0.3]
    p = panel(robot)
    p.name_edit.setText("Pick")
    point = p.teach_current()
    assert point.positions == (0.1, -0.2, 0.3) and point.pose.position == pytest.approx((0.4, -0.2, 0.7))
    assert p.name_edit.text() == "P1"                                 # the next free name
    assert p.points_table.rowCount() == 1 and p.points_table.item(0, 0).text() == "Pick"
    p.set_marker_fields(Pose("tcp", (0.35, 0.05, 0.45)))
    p.name_edit.setText("Place")
    marker = p.teach_from_marker()
    assert marker.positions == pytest.approx((0.05, 0.05, 0.05)) and robot.calls == []   # IK, no motion
    assert p.rename_point("Pick", "Pick2").name == "Pick2"
    assert p.rename_point("Pick2", "PTP") is None and "keyword" in p.motion_label.text()
    assert p.select_point("Pick2")
    assert p.go_to(p.selected_point(), speed=40.0)
    assert pump(app, lambda: not p.busy)
    assert robot.calls == [("joints", [0.1, -0.2, 0.3], 40.0)]
    assert p.delete_point("Place") and p.store.names() == ["Pick2"]


def test_a_program_with_an_error_reports_every_error_and_does_not_run(app, panel):
    robot = FakeRobot()
    p = panel(robot)
    p.store.teach("P1", J, [0.0, 0.0, 0.0])
    assert p.progress.text() == ""                          # the step bar is empty at idle
    p.editor.setPlainText("PTP P1;\nWAIT 0.1;\n")
    assert p.run()
    assert pump(app, lambda: p.runner.result is not None)
    pump(app, lambda: p.progress.text() == "2 / 2 steps")
    assert p.progress.text() == "2 / 2 steps"
    p.editor.setPlainText("PTP P1;\nWAIT 0.1;\nPTP ;\nPTP Nowhere;\n")
    robot.backend.calls.clear()
    previous = p.runner
    assert p.run() is False
    assert p.progress.text() == ""                          # cleared: no count of the last run's steps
    assert p.runner is previous and robot.backend.calls == []
    assert [str(d) for d in p.diagnostics] == ["line 3, column 5: expected a point name, got ';'",
                                               "line 4, column 5: unknown point 'Nowhere': expected a point of the store; the store has P1"]
    assert p.program_label.text() == "2 errors: line 3, column 5: expected a point name, got ';'"
    cursor = p.editor.textCursor()
    assert (cursor.blockNumber() + 1, cursor.positionInBlock() + 1) == (3, 5)
    assert len(p.editor.extraSelections()) == 2


def test_a_program_runs_highlighting_each_line_and_jog_waits_for_it(app, panel):
    robot = FakeRobot()
    p = panel(robot)
    p.store.teach("P1", J, [0.0, 0.0, 0.0])
    p.store.teach("P2", J, [0.1, 0.0, 0.0], Pose("tcp", (0.3, 0.0, 0.4)))
    p.editor.setPlainText("PTP P1 VEL 30;\nWAIT 0.3;\nLIN P2;\n")
    lines = []
    p.sig.runner_line.connect(lambda line, column: lines.append(line))
    assert p.run()
    pump(app, lambda: p.runner.state == "running" and lines == [1, 2])
    QTest.mouseClick(p.jog_buttons[("joint1", +1)], Qt.LeftButton)   # refused while the program runs
    app.processEvents()
    assert "another motion is running" in p.motion_label.text()
    assert pump(app, lambda: p.runner.result is not None)
    pump(app, lambda: p.program_label.text().startswith("finished"))
    assert p.runner.result.status == "finished" and lines == [1, 2, 3]
    assert robot.backend.calls == [("ptp", "P1", 30.0), ("wait", 0.3), ("lin", "P2", 20.0)]
    assert (p.progress.value(), p.progress.maximum()) == (3, 3)
    assert robot.calls == []


def test_stop_halts_a_go_to_and_the_arm_holds(app, panel):
    robot = FakeRobot(step_time=5.0)
    p = panel(robot)
    p.store.teach("Far", J, [0.5, 0.5, 0.5])
    assert p.go_to("Far")
    pump(app, lambda: robot.calls)
    t = time.monotonic()
    QTest.mouseClick(p.stop_button, Qt.LeftButton)
    assert pump(app, lambda: not p.busy, 2.5) and time.monotonic() - t < 2.5     # not the 5 s step
    app.processEvents()
    assert robot.halts == 1 and robot.q == [0.0, 0.0, 0.0]
    assert p.motion_label.text() == "go to Far: halted"


def test_pose_helpers():
    turned = jogged_pose(Pose("tcp", (0.0, 0.0, 0.0)), "yaw", math.pi / 2)
    assert turned.orientation == pytest.approx((0.0, 0.0, math.sqrt(0.5), math.sqrt(0.5)))
    assert jogged_pose(Pose("tcp", (0.1, 0.2, 0.3)), "y", -0.05).position == pytest.approx((0.1, 0.15, 0.3))
    assert next_point_name(["P1", "p2", "Home"]) == "P3"


def test_without_a_display_the_window_is_the_panel_alone_and_says_so(app):
    from modbot_rviz_panel.window_ros import PanelWindow
    window = PanelWindow(FakeRobot(), PointStore(":memory:"))
    try:
        note = "RViz not shown: no display (Qt platform 'offscreen'); the panel runs alone"
        assert window.rviz_frame is None and window.centralWidget() is window.panel
        assert window.rviz_label.text() == note                          # the status bar
        assert note in window.panel.messages                             # and the log
    finally:
        window.close()
