"""RobotModel: KDL kinematics and dynamics, checked against independent computations."""
import array
import math

import numpy as np
import pytest

from modbot_description import build_urdf, load_config, shipped_configs
from modbot_kdl.errors import ModelError
from modbot_kdl.model import RobotModel

from lagrange_euler import LagrangeEuler


@pytest.fixture(scope="module", params=shipped_configs())
def model(request):
    return RobotModel.from_config(request.param)


def test_fk_at_zero_of_thesis_3dof():
    m = RobotModel.from_config("thesis_3dof")
    assert m.fk([0, 0, 0])[:3, 3] == pytest.approx([0.336, 0.0, 0.427], abs=1e-12)
    assert m.joint_names == ["joint1", "joint2", "joint3"] and m.n == 3
    assert m.lower == pytest.approx([-2 * math.pi] * 3) and m.effort_limits == pytest.approx([6.0] * 3)


def test_fk_matches_the_urdf_and_the_dh_table(model):
    from modbot_description import dh_table
    table = dh_table(model.urdf)
    rng = np.random.default_rng(1)
    for q in rng.uniform(-3, 3, (10, model.n)):
        assert model.fk(q) == pytest.approx(table.transform(q), abs=1e-12)


def test_all_links_poses_are_consistent():
    m = RobotModel.from_config("thesis_3dof", tip_link="tcp")
    q = [0.3, -0.4, 0.9]
    poses = m.fk(q, all_links=True)
    assert poses["tcp"] == pytest.approx(m.fk(q))
    assert poses["base_link"] == pytest.approx(np.eye(4))
    assert poses["tool0"] == pytest.approx(RobotModel.from_config("thesis_3dof").fk(q))


def test_jacobian_matches_finite_differences(model):
    rng = np.random.default_rng(2)
    q = rng.uniform(-2, 2, model.n)
    J, h = model.jacobian(q), 1e-6
    for k in range(model.n):
        dq = np.zeros(model.n)
        dq[k] = h
        T1, T0 = model.fk(q + dq), model.fk(q - dq)
        assert (T1[:3, 3] - T0[:3, 3]) / (2 * h) == pytest.approx(J[:3, k], abs=1e-8)
        dR = (T1[:3, :3] - T0[:3, :3]) / (2 * h) @ model.fk(q)[:3, :3].T     # skew(ω)
        assert [dR[2, 1], dR[0, 2], dR[1, 0]] == pytest.approx(J[3:, k], abs=1e-8)


def test_singularity_at_the_stretched_pose_not_at_a_regular_one():
    m = RobotModel.from_config("thesis_3dof")
    assert m.is_singular([0, 0, 0])
    assert m.det([0, 0, 0]) == pytest.approx(0.0, abs=1e-12)
    q = [0.2, 0.6, 1.1]
    assert not m.is_singular(q) and m.det(q) > 1e-4
    assert m.det(q) == pytest.approx(abs(np.linalg.det(m.jacobian(q)[:3])))      # eq. 3.12, sign-free
    assert m.manipulability(q) > 0


def test_bad_joint_vectors_are_refused_by_name():
    m = RobotModel.from_config("thesis_3dof")
    with pytest.raises(ValueError, match=r"q\[1\] \(joint2\) is nan"):
        m.fk([0, float("nan"), 0])
    with pytest.raises(ValueError, match="3 needed for joint1, joint2, joint3"):
        m.jacobian([0, 0])
    with pytest.raises(ModelError, match=r"qd\[2\] \(joint3\) is inf"):
        m.rnea([0, 0, 0], [0, 0, math.inf], [0, 0, 0])
    with pytest.raises(ValueError, match="sequence of 3 numbers"):
        m.gravity("abc")


def test_reused_kdl_arrays_give_the_numbers_of_a_fresh_model():
    """The compiled model reuses its JntArrays and solvers: any order of calls, repeated or new
    states, lists, tuples, buffers, ints, float32 and strided arrays give exactly a fresh model's
    numbers."""
    m = RobotModel.from_config("arm_6dof")
    rng = np.random.default_rng(7)
    states = rng.uniform(-2, 2, (4, 3, m.n))
    calls = [("rnea", 3), ("gravity", 1), ("fk", 1), ("coriolis", 2), ("mass_matrix", 1), ("jacobian", 1)]
    for k in [0, 0, 1, 0, 2, 2, 3, 1]:
        for name, args in calls:
            for convert in (lambda a: a, list, tuple, lambda a: array.array("d", a), lambda a: a.astype(np.float32),
                            lambda a: np.repeat(a, 2)[::2]):
                values = [convert(v) for v in states[k][:args]]
                fresh = getattr(RobotModel(m._kdl), name)(*values)      # new KDL arrays and solvers
                assert np.array_equal(getattr(m, name)(*values), fresh), (name, k)
    assert np.array_equal(m.gravity([0] * m.n), RobotModel(m._kdl).gravity(np.zeros(m.n)))


def _pykdl(values):
    import PyKDL
    a = PyKDL.JntArray(len(values))
    for i, x in enumerate(values):
        a[i] = x
    return a


@pytest.mark.parametrize("robot", ["arm_6dof", "thesis_3dof", "ur5"])
def test_compiled_solvers_give_exactly_pykdls_numbers(robot):
    """rnea (with and without a tip wrench), gravity, fk, jacobian, mass_matrix and coriolis of
    modbot_kdl._kdl equal PyKDL's solvers on the model's PyKDL chain bit for bit, with a payload too."""
    import PyKDL
    from pathlib import Path
    if robot == "ur5":
        base = RobotModel.from_urdf((Path(__file__).parents[2] / "bench" / "robots" / "ur5.urdf").read_text())
    else:
        base = RobotModel.from_config(robot)
    rng = np.random.default_rng(11)
    for m in (base, base.with_payload(0.7, com=(0.01, -0.02, 0.05))):
        n, g = m.n, PyKDL.Vector(*m.gravity_vector)
        fk, jac = PyKDL.ChainFkSolverPos_recursive(m.chain), PyKDL.ChainJntToJacSolver(m.chain)
        rne, dyn = PyKDL.ChainIdSolver_RNE(m.chain, g), PyKDL.ChainDynParam(m.chain, g)
        for _ in range(10):
            q, qd, qdd = (rng.uniform(-3, 3, n) for _ in range(3))
            f = rng.uniform(-5, 5, 6)
            jq, jqd, jqdd, tau = _pykdl(q), _pykdl(qd), _pykdl(qdd), PyKDL.JntArray(n)
            frame = PyKDL.Frame()
            fk.JntToCart(jq, frame)
            assert np.array_equal(m.fk(q), [[frame.M[i, j] for j in range(3)] + [frame.p[i]] for i in range(3)]
                                  + [[0, 0, 0, 1]])
            wrenches = [PyKDL.Wrench() for _ in range(m.chain.getNrOfSegments())]
            rne.CartToJnt(jq, jqd, jqdd, wrenches, tau)
            assert np.array_equal(m.rnea(q, qd, qdd), list(tau))
            R = frame.M.Inverse()          # the tip wrench in the tip frame, as KDL's RNE takes it
            wrenches[-1] = PyKDL.Wrench(R * PyKDL.Vector(*f[:3]), R * PyKDL.Vector(*f[3:]))
            rne.CartToJnt(jq, jqd, jqdd, wrenches, tau)
            assert np.array_equal(m.rnea(q, qd, qdd, f_ext=f), list(tau))
            dyn.JntToGravity(jq, tau)
            assert np.array_equal(m.gravity(q), list(tau))
            dyn.JntToCoriolis(jq, jqd, tau)
            assert np.array_equal(m.coriolis(q, qd), list(tau))
            M, J = PyKDL.JntSpaceInertiaMatrix(n), PyKDL.Jacobian(n)
            dyn.JntToMass(jq, M)
            assert np.array_equal(m.mass_matrix(q), [[M[i, j] for j in range(n)] for i in range(n)])
            jac.JntToJac(jq, J)
            assert np.array_equal(m.jacobian(q), [[J[i, j] for j in range(n)] for i in range(6)])
            poses = m.fk(q, all_links=True)
            fk.JntToCart(jq, frame, n)
            assert np.array_equal(poses[m._kdl.segments[n - 1].name][:3, 3], list(frame.p))


@pytest.mark.parametrize("call", ["fk", "jacobian", "gravity", "mass_matrix", "coriolis", "rnea"])
def test_bad_inputs_to_every_call_raise_model_error_naming_the_joint(call):
    m = RobotModel.from_config("thesis_3dof")
    arity = {"coriolis": 2, "rnea": 3}.get(call, 1)
    good = [np.array([0.1, 0.2, 0.3])] * arity
    what = ["q", "qd", "qdd"][arity - 1]
    for bad, message in [(np.array([0.1, np.nan, 0.3]), rf"{what}\[1\] \(joint2\) is nan"),
                         ([0.1, 0.2, -math.inf], rf"{what}\[2\] \(joint3\) is -inf"),
                         (np.zeros(4), rf"{what} has 4 values; 3 needed for joint1, joint2, joint3"),
                         ([0.0, 0.0], rf"{what} has 2 values; 3 needed for joint1, joint2, joint3"),
                         (np.zeros((3, 3)), f"{what} must be a sequence of 3 numbers"),
                         (["a", "b", "c"], f"{what} must be a sequence of 3 numbers"),
                         ("abc", f"{what} must be a sequence of 3 numbers"),
                         (None, f"{what} must be a sequence of 3 numbers")]:
        with pytest.raises(ModelError, match=message):
            getattr(m, call)(*good[:-1], bad)
    with pytest.raises(ModelError, match="f_ext must be 6 finite numbers"):
        m.rnea(*[good[0]] * 3, f_ext=[0, 0, np.nan, 0, 0, 0])
    assert np.array_equal(getattr(m, call)(*[[str(x) for x in v] for v in good]), getattr(m, call)(*good))


def test_rnea_equals_lagrange_euler(model):
    le = LagrangeEuler(model.urdf, "base_link", "tool0")
    rng = np.random.default_rng(3)
    for _ in range(5):
        q, qd, qdd = (rng.uniform(-2, 2, model.n) for _ in range(3))
        assert model.rnea(q, qd, qdd) == pytest.approx(le.tau(q, qd, qdd), abs=1e-9)
        assert model.mass_matrix(q) == pytest.approx(le.D(q), abs=1e-12)
        assert model.gravity(q) == pytest.approx(le.G(q), abs=1e-11)
        assert model.coriolis(q, qd) == pytest.approx(le.C(q, qd), abs=1e-9)


def test_mass_matrix_is_symmetric_positive_definite(model):
    rng = np.random.default_rng(4)
    for q in rng.uniform(-3, 3, (5, model.n)):
        M = model.mass_matrix(q)
        assert M == pytest.approx(M.T, abs=1e-15)
        assert np.all(np.linalg.eigvalsh(M) > 0)


def test_payload_adds_a_point_mass_at_the_tip():
    m = RobotModel.from_config("thesis_3dof")
    le = LagrangeEuler(m.urdf, "base_link", "tool0", payload=0.5)
    q = [0.1, -0.3, 0.7]
    assert m.with_payload(0.5).gravity(q) == pytest.approx(le.G(q), abs=1e-11)
    # at the stretched pose a payload at x = 0.336 loads joint 2 by m g x2 with x2 the lever arm
    extra = m.with_payload(1.0).gravity([0, 0, 0]) - m.gravity([0, 0, 0])
    assert abs(extra[1]) == pytest.approx(9.81 * (0.336 - 0.112), abs=1e-12)


def test_external_wrench_at_the_tip():
    m = RobotModel.from_config("arm_6dof")
    q = np.linspace(-0.5, 0.5, 6)
    f = np.array([1.0, -2.0, 3.0, 0.1, 0.2, -0.3])
    tau = m.rnea(q, np.zeros(6), np.zeros(6), f_ext=f) - m.gravity(q)
    assert tau == pytest.approx(-m.jacobian(q).T @ f, abs=1e-12)     # the wrench acts on the robot


ROTATED = """<?xml version="1.0"?>
<robot name="rotated">
  <link name="base"/>
  <link name="a"><inertial><origin xyz="0.1 0.02 -0.03" rpy="0.3 -0.7 1.1"/><mass value="1.3"/>
    <inertia ixx="0.02" ixy="0.001" ixz="-0.002" iyy="0.03" iyz="0.0015" izz="0.04"/></inertial></link>
  <link name="b"><inertial><origin xyz="0.2 0 0.05" rpy="-1.0 0.2 0.4"/><mass value="0.7"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.015"/></inertial></link>
  <link name="c"><inertial><origin xyz="0 0.03 0" rpy="0 0 0"/><mass value="0.2"/>
    <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial></link>
  <link name="tip"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="a"/><origin xyz="0 0 0.3" rpy="0.1 0 0"/>
    <axis xyz="0 0.6 0.8"/><limit lower="-3" upper="3" effort="10" velocity="2"/></joint>
  <joint name="fix" type="fixed"><parent link="a"/><child link="b"/><origin xyz="0.25 0 0" rpy="0 0.5 0"/></joint>
  <joint name="j2" type="prismatic"><parent link="b"/><child link="c"/><origin xyz="0.1 0.1 0" rpy="0 0 0.3"/>
    <axis xyz="1 0 0"/><limit lower="-0.2" upper="0.2" effort="50" velocity="0.5"/></joint>
  <joint name="j3" type="continuous"><parent link="c"/><child link="tip"/><origin xyz="0 0 0.1"/>
    <axis xyz="0 0 1"/></joint>
</robot>"""


def test_any_serial_urdf_rotated_inertias_fixed_and_prismatic_joints():
    m = RobotModel.from_urdf(ROTATED)
    assert (m.base_link, m.tip_link, m.joint_names) == ("base", "tip", ["j1", "j2", "j3"])
    assert m.lower[1] == -0.2 and m.upper[2] == math.inf and m.velocity_limits[0] == 2.0
    le = LagrangeEuler(ROTATED, "base", "tip")
    rng = np.random.default_rng(5)
    for _ in range(5):
        q, qd, qdd = (rng.uniform(-1, 1, 3) for _ in range(3))
        assert m.rnea(q, qd, qdd) == pytest.approx(le.tau(q, qd, qdd), abs=1e-9)


def test_unknown_links_and_branching_urdfs_are_explained():
    with pytest.raises(ModelError, match="no link 'flange'"):
        RobotModel.from_urdf(ROTATED, tip_link="flange")
    xml = build_urdf(load_config("thesis_3dof"))
    assert RobotModel.from_urdf(xml).tip_link == "tool0"        # branches at the gripper: tool0
    with pytest.raises(ModelError, match="cannot be parsed"):
        RobotModel.from_urdf("<robot")
