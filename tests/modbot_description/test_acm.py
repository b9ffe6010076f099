"""The allowed collision matrix, generated as MoveIt's Setup Assistant does."""
import xml.etree.ElementTree as ET

import pytest
from urdf_parser_py.urdf import URDF

from modbot_description import GripperKinematics, build_urdf, load_config, load_library
from modbot_description.acm import _Scene, compute_acm

LIB = load_library()


@pytest.fixture(scope="module")
def thesis_3dof():
    xml = build_urdf(load_config("thesis_3dof"))
    return xml, compute_acm(xml, GripperKinematics(LIB.gripper.fourbar), samples=1000, seed=4)


def test_links_joined_by_a_joint_are_adjacent(thesis_3dof):
    xml, acm = thesis_3dof
    robot = URDF.from_xml_string(xml)
    with_geometry = {link.name for link in robot.links if link.collisions}
    joined = {tuple(sorted((j.parent, j.child))) for j in robot.joints
              if j.parent in with_geometry and j.child in with_geometry}
    assert joined and all(acm.disabled[p] == "Adjacent" for p in joined)
    # through the geometry-less tool0: the last coupling and the gripper body
    assert acm.disabled[("gripper_base_link", "module3_coupling")] == "Adjacent"
    assert ("base_link", "module1_housing") in joined


def test_default_pairs_collide_at_zero_and_checked_pairs_can_collide(thesis_3dof):
    xml, acm = thesis_3dof
    scene = _Scene(xml)
    try:
        scene.set({})
        at_zero = scene.colliding_pairs()
    finally:
        scene.close()
    defaults = {p for p, r in acm.disabled.items() if r == "Default"}
    assert defaults <= at_zero
    assert acm.enabled, "some pairs must stay checked (e.g. the gripper against the base)"
    assert not set(acm.enabled) & set(acm.disabled)


def test_seeded_and_reproducible(thesis_3dof):
    xml, acm = thesis_3dof
    again = compute_acm(xml, GripperKinematics(LIB.gripper.fourbar), samples=1000, seed=4)
    assert again.disabled == acm.disabled
    assert again.srdf() == acm.srdf()


def test_srdf_output_is_moveit_shaped(thesis_3dof):
    _, acm = thesis_3dof
    root = ET.fromstring(acm.srdf("tcp", ["base_ll2_joint"]).split("\n", 2)[2])
    assert root.tag == "robot" and root.find("group/chain").attrib == {"base_link": "base_link", "tip_link": "tcp"}
    assert root.find("passive_joint").attrib["name"] == "base_ll2_joint"
    reasons = {e.attrib["reason"] for e in root.findall("disable_collisions")}
    assert reasons <= {"Adjacent", "Default", "Always", "Never"} and "Adjacent" in reasons and "Never" in reasons
