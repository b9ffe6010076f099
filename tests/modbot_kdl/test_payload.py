"""Static payload analysis in the extended pose (thesis §3.5)."""
import numpy as np
import pytest

from modbot_description import load_config, load_library
from modbot_kdl.model import RobotModel
from modbot_kdl.payload import payload_analysis, plot_payload

CONFIGS = ("thesis_3dof", "arm_4dof", "arm_5dof")
LIB = load_library()
STALL = LIB.active.actuator["stall_torque"]


@pytest.fixture(scope="module", params=CONFIGS)
def analysed(request):
    model = RobotModel.from_config(request.param, tip_link="tcp")
    return model, payload_analysis(model)


def test_the_limiting_joint_is_exactly_at_the_stall_torque(analysed):
    model, r = analysed
    torques = np.abs(model.with_payload(r.payload).gravity(r.q))
    assert STALL == 6.0
    assert torques[r.joint_names.index(r.limiting_joint)] == pytest.approx(STALL, abs=1e-9)
    assert np.all(torques <= STALL + 1e-9)
    assert np.max(np.abs(model.with_payload(r.payload + 0.001).gravity(r.q))) > STALL   # 1 g more is too much
    assert np.abs(r.torques) == pytest.approx(torques)


def test_bending_moment_at_each_horizontal_joint_is_its_gravity_torque(analysed):
    # The diagram is statics over the URDF's link masses; the torques come from KDL's dynamics.
    model, r = analysed
    torques = model.with_payload(r.payload).gravity(r.q)
    horizontal = [j for j, a in enumerate(r.joint_axes) if abs(a[2]) < 1e-9 and abs(np.dot(a, r.direction)) < 1e-9]
    assert len(horizontal) >= 2
    for j in horizontal:
        assert r.moment_at(r.joint_s[j]) == pytest.approx(abs(torques[j]), abs=1e-9)
    vertical = [j for j, a in enumerate(r.joint_axes) if abs(abs(a[2]) - 1.0) < 1e-9]
    assert abs(torques[vertical]).max() < 1e-9          # vertical axes carry no gravity torque


def test_root_shear_is_the_weight_of_everything_the_joints_move(analysed):
    model, r = analysed
    config = load_config(r.robot)
    mass = config.dof * LIB.active.inertial.mass + LIB.gripper.inertial.mass + r.payload
    assert r.shear_at(-1e-9) == pytest.approx(9.81 * mass, rel=1e-9)
    s, shear, moment = r.diagram()
    assert shear[-1] == 0.0 and moment[-1] == pytest.approx(0.0, abs=1e-12)
    assert np.all(np.diff(moment) <= 1e-12)              # a cantilever's moment falls towards the tip


def test_q_zero_is_the_stretched_horizontal_pose(analysed):
    model, r = analysed
    assert np.all(r.q == 0.0)
    assert np.all(np.diff(r.joint_s) > 0) and r.loads[-1].name == "payload"
    assert r.loads[-1].s == max(l.s for l in r.loads)
    reach = lambda q: np.hypot(*model.fk(q)[:2, 3])
    rng = np.random.default_rng(0)
    assert max(reach(q) for q in rng.uniform(model.lower, model.upper, size=(300, model.n))) < reach(r.q)


def test_each_added_module_lowers_the_payload():
    payloads = [payload_analysis(RobotModel.from_config(c, tip_link="tcp")).payload for c in CONFIGS]
    assert payloads[0] > payloads[1] > payloads[2] > 0
    # Hanging the payload at tool0 instead of between the fingertips shortens its lever arm.
    assert payload_analysis(RobotModel.from_config("thesis_3dof")).payload > payloads[0]


def test_plot_is_a_png(tmp_path, analysed):
    _, r = analysed
    path = tmp_path / "payload.png"
    plot_payload(r, str(path))
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 10000


def test_bad_requests_are_refused():
    model = RobotModel.from_config("thesis_3dof", tip_link="tcp")
    with pytest.raises(ValueError, match="stall torque must be a finite number > 0"):
        payload_analysis(model, stall_torque=0.0)
    with pytest.raises(ValueError, match="joint2 needs [0-9.]+ N·m to hold the arm itself"):
        payload_analysis(model, stall_torque=0.5)
    with pytest.raises(ValueError, match="pose has 2 values"):
        payload_analysis(model, pose=[0.0, 0.0])
    with pytest.raises(ValueError, match="no joint carries the payload"):
        payload_analysis(model, pose=[0.0, -np.pi / 2, 0.0])      # arm straight up
