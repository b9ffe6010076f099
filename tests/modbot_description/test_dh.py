"""DH read back from URDFs: Table 3.1 for thesis_3dof, §2.3.2's optimum, and any serial URDF."""
import math

import numpy as np
import pytest

from modbot_description import build_urdf, dh_table, load_config, shipped_configs
from modbot_description.dh import urdf_fk
from modbot_description.library import pose


def craig(alpha, a, theta, d):
    """One eq. 2.1 matrix, written out as in the thesis (independent of the code under test)."""
    ca, sa, ct, st = math.cos(alpha), math.sin(alpha), math.cos(theta), math.sin(theta)
    return np.array([[ct, -st, 0, a], [st * ca, ct * ca, -sa, -sa * d], [st * sa, ct * sa, ca, ca * d], [0, 0, 0, 1]])


TABLE_3_1 = [(0.0, 0.0, 0.427), (-90.0, 0.112, 0.0), (180.0, 0.112, 0.0434), (180.0, 0.112, 0.0434)]


def test_thesis_3dof_is_table_3_1():
    table = dh_table(build_urdf(load_config("thesis_3dof")))
    got = [(math.degrees(r.alpha), r.a, r.d) for r in table.rows]
    assert got == [pytest.approx(row, abs=1e-12) for row in TABLE_3_1]
    assert all(abs(r.theta) < 1e-12 for r in table.rows)
    assert [r.joint for r in table.rows] == ["joint1", "joint2", "joint3", None]
    assert table.base_offset == (0.0, 0.0)


def test_tool0_at_zero_and_away_from_zero_matches_eq_2_1_and_3_6_to_3_8():
    xml = build_urdf(load_config("thesis_3dof"))
    table = dh_table(xml)
    assert table.transform([0, 0, 0])[:3, 3] == pytest.approx([0.336, 0.0, 0.427], abs=1e-12)
    rng = np.random.default_rng(7)
    for q in rng.uniform(-math.pi, math.pi, (20, 3)):
        T = np.eye(4)
        for (alpha, a, d), theta in zip(TABLE_3_1, list(q) + [0.0]):
            T = T @ craig(math.radians(alpha), a, theta, d)
        t1, t2, t3 = q
        px = 0.112 * math.cos(t1) * math.cos(t2 - t3) + 0.112 * math.cos(t1) * math.cos(t2) + 0.112 * math.cos(t1)
        py = 0.112 * math.sin(t1) * math.cos(t2 - t3) + 0.112 * math.sin(t1) * math.cos(t2) + 0.112 * math.sin(t1)
        pz = -0.112 * math.sin(t2 - t3) - 0.112 * math.sin(t2) + 0.427
        assert T[:3, 3] == pytest.approx([px, py, pz], abs=1e-12)          # eqs. 3.6-3.8
        assert table.transform(q) == pytest.approx(T, abs=1e-12)
        from urdf_parser_py.urdf import URDF
        chain = [URDF.from_xml_string(xml).joint_map[n] for n in
                 URDF.from_xml_string(xml).get_chain("base_link", "tool0", links=False)]
        assert urdf_fk(chain, q) == pytest.approx(T, abs=1e-12)


def test_thesis_2dof_carries_the_design_study_optimum():
    table = dh_table(build_urdf(load_config("thesis_2dof")))
    (r1, r2, r3) = table.rows
    assert (r1.alpha, r1.a, r1.d) == pytest.approx((0.0, 0.0, 0.4454), abs=1e-12)
    assert (r2.alpha, r2.a, r2.d) == pytest.approx((1.79, 0.112, 0.0521), abs=1e-9)
    assert (abs(r3.alpha), r3.a, r3.d) == pytest.approx((math.pi, 0.112, 0.04131), abs=1e-12)


@pytest.mark.parametrize("name", shipped_configs())
def test_every_shipped_config_has_a_dh_table_with_module_lengths(name):
    table = dh_table(build_urdf(load_config(name)))
    assert [r.a for r in table.rows[1:]] == pytest.approx([0.112] * (len(table.rows) - 1))


def _serial_urdf(rows):
    """A plain URDF (links l0..ln, revolute joints) whose joint origins are the given modified DH rows."""
    links = "".join(f'<link name="l{i}"/>' for i in range(len(rows) + 1))
    joints = ""
    for i, (alpha, a, theta, d) in enumerate(rows):
        T = pose(rpy=(alpha, 0, 0)) @ pose((a, 0, 0)) @ pose(rpy=(0, 0, theta)) @ pose((0, 0, d))
        from modbot_description.library import matrix_rpy
        xyz = " ".join(repr(x) for x in T[:3, 3])
        rpy = " ".join(repr(x) for x in matrix_rpy(T[:3, :3]))
        kind = "revolute" if i < len(rows) - 1 else "fixed"
        joints += (f'<joint name="j{i + 1}" type="{kind}"><parent link="l{i}"/><child link="l{i + 1}"/>'
                   f'<origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="0 0 1"/>'
                   f'<limit lower="-3" upper="3" effort="1" velocity="1"/></joint>')
    return f'<?xml version="1.0"?><robot name="generic">{links}{joints}</robot>'


def test_any_serial_urdf_gives_back_its_dh_parameters():
    rng = np.random.default_rng(3)
    for _ in range(10):
        n = 5
        rows = [(0.0, 0.0, rng.uniform(-1, 1), rng.uniform(0.1, 0.5))]
        rows += [(rng.uniform(0.3, 2.8) * rng.choice([-1, 1]), rng.uniform(0.05, 0.4), rng.uniform(-3, 3),
                  rng.uniform(-0.2, 0.2)) for _ in range(n)]
        table = dh_table(_serial_urdf(rows), "l0", f"l{n + 1}")
        got = [(r.alpha, r.a, r.theta, r.d) for r in table.rows]
        assert got == [pytest.approx(row, abs=1e-9) for row in rows]
