"""Planners shared by the planner tests (made once: the ACM takes a moment); each test gets an empty scene."""
import pytest

from modbot_planner.planner import Planner

ACM_SAMPLES = 2000       # fewer than the default 10,000: enough for these tests, and faster


def _fresh(planner):
    for name in planner.scene.attached_names():
        planner.detach(name, [0.0] * planner.n)
    planner.scene.clear()
    return planner


@pytest.fixture(scope="session")
def _p3():
    planner = Planner.from_config("thesis_3dof", acm_samples=ACM_SAMPLES, seed=1)
    yield planner
    planner.close()


@pytest.fixture(scope="session")
def _p6():
    planner = Planner.from_config("arm_6dof", acm_samples=ACM_SAMPLES, seed=1)
    yield planner
    planner.close()


@pytest.fixture
def p3(_p3):
    yield _fresh(_p3)
    _fresh(_p3)


@pytest.fixture
def p6(_p6):
    yield _fresh(_p6)
    _fresh(_p6)
