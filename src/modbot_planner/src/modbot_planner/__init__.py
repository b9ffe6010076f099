"""modbot_planner: motion planning for modbot arms (thesis §5.4, the flow chart of Fig. 5.12).

Pure Python (no rospy), on OMPL's Python bindings, pybullet and modbot_kdl. ``Planner`` is the
core a node wraps: ``plan`` (OMPL RRT* by default, others by name), ``ptp`` and ``lin`` (Pilz
style), each returning a ``MotionPlan`` whose ``trajectory`` is a ``JointTrajectory``
(trajectory_msgs-shaped points); the planning scene (``PlanningScene``: boxes, spheres,
cylinders, a table plane; attached objects); collision checking (``CollisionChecker``); time
parameterization (``time_parameterize``). Every failure is a ``PlanningError`` with the message
for the user.

Modules: scene.py (objects), collision.py (pybullet checks), planning.py (OMPL), goals.py (joint,
pose and named goals, IK), timing.py (TOTG-like time parameterization), motions.py (LIN),
planner.py (``Planner``).
"""
from modbot_planner.errors import PlanningError
from modbot_planner.scene import AttachedObject, Box, Cylinder, Plane, PlanningScene, Sphere, WorldObject
from modbot_planner.collision import CollisionChecker, Contact
from modbot_planner.goals import JointGoal, NamedGoal, PoseGoal
from modbot_planner.planning import PLANNERS
from modbot_planner.timing import JointTrajectory, TrajectoryPoint, time_parameterize
from modbot_planner.planner import MotionPlan, Planner

__all__ = [
    "PlanningError", "AttachedObject", "Box", "Cylinder", "Plane", "PlanningScene", "Sphere", "WorldObject",
    "CollisionChecker", "Contact", "JointGoal", "NamedGoal", "PoseGoal", "PLANNERS", "JointTrajectory",
    "TrajectoryPoint", "time_parameterize", "MotionPlan", "Planner",
]
