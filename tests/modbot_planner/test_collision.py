"""Collision checking: agrees with pybullet's own contacts, honours the ACM, padding, attached objects."""
import numpy as np
import pybullet
import pytest

from modbot_description.acm import _Scene
import box_reference
from modbot_planner.boxes import FREE, HIT, UNKNOWN
from modbot_planner.collision import CollisionChecker
from modbot_planner.errors import PlanningError
from modbot_planner.scene import Box, Sphere

BOX = ((0.08, 0.3, 0.2), (0.22, 0.0, 0.45))       # size, centre: in front of thesis_3dof's shoulder


def reference_collisions(scene, box_body, q, joint_names, disabled, padding):
    """Colliding pairs found independently: an unfiltered pybullet client, ACM applied afterwards."""
    scene.set(dict(zip(joint_names, q)))
    pairs = {p for p in scene.colliding_pairs() if p not in disabled}
    for c in pybullet.getClosestPoints(scene.body, box_body, padding, physicsClientId=scene.client):
        if c[8] < padding:
            pairs.add(tuple(sorted((scene.link_names[c[3]], "box"))))
    return pairs


@pytest.fixture
def reference(p3):
    scene = _Scene(p3.urdf)
    shape = pybullet.createCollisionShape(pybullet.GEOM_BOX, halfExtents=[s / 2 for s in BOX[0]],
                                          physicsClientId=scene.client)
    box = pybullet.createMultiBody(0, shape, basePosition=BOX[1], physicsClientId=scene.client)
    yield scene, box
    scene.close()


def random_states(model, n, seed):
    rng = np.random.default_rng(seed)
    return rng.uniform(-np.pi, np.pi, (n, model.n))


def test_validity_agrees_with_pybullet_contacts(p3, reference):
    scene, box = reference
    p3.scene.add_box("box", *BOX)
    disabled = set(p3.acm.disabled)
    kinds = {"free": 0, "self": 0, "box": 0}
    for q in random_states(p3.model, 300, seed=2):
        expected = reference_collisions(scene, box, q, p3.joint_names, disabled, p3.checker.padding)
        found = {tuple(sorted((c.a, c.b))) for c in p3.contacts(q)}
        assert found == expected, q
        assert p3.checker.is_valid(q) == (not expected)
        kinds["free"] += not expected
        kinds["box"] += any("box" in pair for pair in expected)
        kinds["self"] += any("box" not in pair for pair in expected)
    assert min(kinds.values()) > 20, kinds          # free states, self- and world collisions were all tried


def test_acm_disabled_pairs_never_report(p3, reference):
    scene, _ = reference
    disabled = set(p3.acm.disabled)
    colliding_disabled = 0
    for q in random_states(p3.model, 300, seed=3):
        scene.set(dict(zip(p3.joint_names, q)))
        colliding_disabled += bool(scene.colliding_pairs() & disabled)
        assert not {tuple(sorted((c.a, c.b))) for c in p3.contacts(q)} & disabled
    assert colliding_disabled > 100              # they do touch: the filter is doing the work


def test_padding_keeps_links_away_from_world_objects(p3):
    q = np.zeros(3)
    above = p3.checker.link_pose(q, "tool0")[:3, 3] + np.array([0.0, 0.0, 0.2])
    bare = CollisionChecker(p3.urdf, p3.joint_names, p3.acm, p3.scene, padding=0.0)
    try:
        p3.scene.add_sphere("ball", 0.05, above)
        gap = bare.distance(q, to="ball").distance
        p3.scene.add_sphere("ball", 0.05, above - np.array([0.0, 0.0, gap - 0.005]))   # 5 mm above the arm
        assert bare.distance(q, to="ball").distance == pytest.approx(0.005, abs=2e-4)
        assert bare.is_valid(q)
        assert not p3.checker.is_valid(q)            # inside the 1 cm padding
        assert p3.contacts(q)[0].b == "ball"
    finally:
        bare.close()


def test_touch_links_of_a_world_object_may_touch_it(p3):
    p3.scene.add_plane("table")                  # base_link stands on it
    assert p3.checker.is_valid(np.zeros(3))
    p3.scene.add_plane("table", touch_links=())
    assert "base_link – table" in p3.checker.describe(np.zeros(3))


def test_attached_object_moves_with_the_link(p3):
    q_grasp = np.array([0.3, -0.6, 1.1])
    tcp = p3.checker.link_pose(q_grasp, "tcp")
    p3.scene.add_box("part", (0.03, 0.03, 0.08), tcp)      # between the open fingers
    assert not p3.checker.is_valid(q_grasp)                # a world object: the fingers are too close
    p3.attach("part", q_grasp, link="tcp")
    assert p3.checker.is_valid(q_grasp), "the gripper (its touch links) may touch what it holds"
    assert p3.scene.names() == [] and p3.scene.attached_names() == ["part"]
    q_far = np.array([-1.2, -1.0, 0.5])
    part_far = p3.checker.link_pose(q_far, "tcp")[:3, 3]
    # a probe where the part is at q_far, clear of the arm
    p3.scene.add_sphere("probe", 0.01, part_far + p3.checker.link_pose(q_far, "tcp")[:3, 2] * 0.03)
    assert not p3.checker.is_valid(q_far)
    assert {c.a for c in p3.contacts(q_far)} == {"part"}
    assert p3.checker.is_valid(q_grasp)                    # the part left with the tool
    p3.scene.remove("probe")
    p3.detach("part", q_far)
    assert np.allclose(p3.scene.world["part"].pose, p3.checker.link_pose(q_far, "tcp"), atol=1e-6)
    assert p3.checker.is_valid(q_far), "the fingers may still touch the part where it was left"


def test_attached_object_collides_with_the_arm_outside_its_touch_links(p3):
    q = np.zeros(3)
    p3.attach("rod", q, link="tcp", shape=Box((0.02, 0.02, 0.5)), pose=(0.0, 0.0, -0.25))
    assert not p3.checker.is_valid(q)            # it pokes back into the housings
    assert any(c.a == "rod" or c.b == "rod" for c in p3.contacts(q))


def test_motion_checks_bound_the_robots_motion(p3):
    radii = p3.checker.radii
    assert np.all(np.diff(radii) < 0) and radii[0] > 0.336          # farther joints move less; j1 reaches the tool
    q_a, q_b = np.zeros(3), np.array([0.5, 0.0, 0.0])
    moved = np.linalg.norm(p3.model.fk(q_b)[:3, 3] - p3.model.fk(q_a)[:3, 3])
    assert moved <= p3.checker.displacement_bound(q_b - q_a)
    p3.scene.add_box("wall", (0.05, 0.05, 0.05), p3.model.fk([0.25, 0.0, 0.0])[:3, 3])
    hit = p3.checker.check_motion(q_a, q_b)
    assert hit is not None and 0 < hit.fraction < 0.5 and "wall" in hit.pairs()


def test_scene_errors_say_what_is_wrong(p3):
    with pytest.raises(PlanningError, match="box size y must be a positive number"):
        p3.scene.add_box("b", (0.1, -0.1, 0.1), (0, 0, 0))
    with pytest.raises(PlanningError, match="no world object 'nothing'"):
        p3.scene.remove("nothing")
    with pytest.raises(PlanningError, match="is a robot link"):
        p3.attach("tool0", np.zeros(3), shape=Sphere(0.01))
    p3.attach("ball", np.zeros(3), shape=Sphere(0.01))
    with pytest.raises(PlanningError, match="attached to tool0: detach it first"):
        p3.scene.remove("ball")



def test_held_fingers_follow_the_gripper_servo(p3):
    q = np.array([0.3, -0.6, 1.1])
    p3.scene.add_sphere("bead", 0.005, p3.checker.link_pose(q, "tcp"))      # between the fingertips
    assert p3.checker.is_valid(q)                                          # open: the fingers are clear
    try:
        p3.hold_gripper(p3.gripper.servo_closed)
        touching = {tuple(sorted((c.a, c.b))) for c in p3.contacts(q)}
        fingers = {f"{side}_l{k}" for side in ("left", "right") for k in (2, 3, 4)}
        assert touching and all("bead" in pair for pair in touching)
        assert {link for pair in touching for link in pair} - {"bead"} <= fingers
        p3.scene.remove("bead")
        assert p3.checker.is_valid(q), "the closed fingers' own links never count: they move as one body"
    finally:
        p3.hold_gripper(p3.gripper.servo_open)
    with pytest.raises(PlanningError, match="servo angle 200 deg outside the gripper's range"):
        p3.hold_gripper(200)


# --- the box bounds (boxes.py) behind valid_batch and motion_valid ------------------------------

def _mixed_scene(planner):
    """A plane, a tilted box, a sphere and a cylinder around the arm's workspace."""
    s = planner.scene
    s.add_plane("table")
    s.add_box("crate", (0.1, 0.3, 0.25), (0.25, 0.05, 0.45, 0.3, 0.2, 0.5))
    s.add_sphere("ball", 0.06, (-0.15, 0.2, 0.55))
    s.add_cylinder("post", 0.04, 0.5, (0.0, -0.3, 0.5, 0.4, 0.0, 0.0))


@pytest.mark.parametrize("robot", ["p3", "p6"])
def test_box_bounds_never_contradict_pybullet(robot, request):
    """Every state the bounds call free is free for pybullet, every one they call a hit collides
    (self pairs by the ACM, world objects by the padding), and valid_batch equals is_valid."""
    planner = request.getfixturevalue(robot)
    _mixed_scene(planner)
    checker = planner.checker
    Q = np.concatenate([random_states(planner.model, 600, 5) * 2,          # ±2π: many self collisions
                        random_states(planner.model, 600, 6) * 0.5])       # near q = 0: near the objects
    checker._sync()
    status = checker._boxes.classify(Q)
    exact = np.array([checker.is_valid(q) for q in Q])
    assert exact[status == FREE].all() and not exact[status == HIT].any()
    assert np.count_nonzero(status == UNKNOWN) < 0.1 * len(Q)          # the bounds decide most states
    assert 0.05 < exact.mean() < 0.95                                   # both kinds are in the sample
    assert np.array_equal(checker.valid_batch(Q), exact)


@pytest.mark.parametrize("robot", ["p3", "p6"])
def test_compiled_box_bounds_classify_like_the_numpy_reference(robot, request):
    """The kernel (modbot_planner._boxes) gives box_reference's verdict on every state, with the
    fingers open and closed; motion checks' stop_at_hit ends exactly at the first HIT."""
    planner = request.getfixturevalue(robot)
    _mixed_scene(planner)
    checker = planner.checker
    Q = np.concatenate([random_states(planner.model, 4000, 11) * 2, random_states(planner.model, 4000, 12) * 0.5])
    try:
        for servo in (planner.gripper.servo_open, planner.gripper.servo_closed):
            planner.hold_gripper(servo)
            checker._sync()
            status = checker._boxes.classify(Q)
            assert np.array_equal(status, box_reference.classify(checker._boxes, Q))
            assert min(np.count_nonzero(status == v) for v in (FREE, HIT, UNKNOWN)) > 50
            first = int(np.argmax(status == HIT))
            assert np.array_equal(checker._boxes.classify(Q, stop_at_hit=True), status[:first + 1])
        wider = checker._boxes.classify(Q, margin=0.02)                # motion checks' margin: a wider padding
        checker._boxes.set_world(planner.scene.world.values(), checker.padding + 0.02)
        assert np.array_equal(wider, box_reference.classify(checker._boxes, Q))
        assert np.count_nonzero(wider == FREE) < np.count_nonzero(checker._boxes.classify(Q, margin=-0.02) == FREE)
    finally:
        checker._boxes.set_world(planner.scene.world.values(), checker.padding)
        planner.hold_gripper(planner.gripper.servo_open)


def test_box_bounds_follow_held_fingers_and_leave_attached_objects_to_pybullet(p6):
    checker = p6.checker
    p6.hold_gripper(p6.gripper.servo_closed)
    try:
        Q = random_states(p6.model, 300, 7)
        assert np.array_equal(checker.valid_batch(Q), [checker.is_valid(q) for q in Q])
    finally:
        p6.hold_gripper(p6.gripper.servo_open)
    p6.scene.add_box("part", (0.03, 0.03, 0.2), (0.3, 0.0, 0.3))
    p6.attach("part", np.zeros(6))
    Q = random_states(p6.model, 200, 8)
    assert np.array_equal(checker.valid_batch(Q), [checker.is_valid(q) for q in Q])


def test_motion_valid_passes_only_lines_that_check_motion_finds_free(p3):
    """motion_valid is check_motion's test with the padding kept by a margin between the states:
    what it passes is free at 5 mm and at 1 mm, what check_motion blocks it refuses."""
    p3.scene.add_box("box", *BOX)
    rng = np.random.default_rng(9)
    free = blocked = 0
    for _ in range(40):
        a, b = rng.uniform(-1.5, 1.5, (2, 3))
        if not (p3.checker.is_valid(a) and p3.checker.is_valid(b)):
            continue
        ok = p3.checker.motion_valid(a, b)
        if ok:
            assert p3.checker.check_motion(a, b) is None and p3.checker.check_motion(a, b, max_step=0.001) is None
        else:
            blocked += p3.checker.check_motion(a, b) is not None
        free += ok
    assert free and blocked
