"""Controllers as ros_control runs them: ``init`` from parameters, then ``starting``, ``update``
(every cycle of the manager's real-time loop) and ``stopping`` (thesis §5.3).

A controller declares the joints it claims and through which command interface (``claims``);
the manager refuses to run two controllers on one joint. It reads the joints' state and writes
their commands through the ``RobotHW``'s joint handles and nothing else, so the same controller
runs on SimHW and on the real servo bus.

Types are named like ros_control's plugins (``modbot_control/JointTrajectoryController``) in
``REGISTRY``, or given as ``python.module:Class`` so third parties add controllers without
touching the manager (pluginlib's role); such a module must lie in ``modbot_control`` or in a
package the manager was told to allow (``~controller_packages``), checked before it is imported;
``reload_libraries`` re-imports their modules (the controller manager's
``reload_controller_libraries``). Parameters are the dict found under ``/<name>/`` (the
layout of ros_control's ``controllers.yaml``).
"""
import importlib
import sys
import types
from dataclasses import dataclass
from typing import Dict, Optional

from modbot_control.errors import ControlError


@dataclass
class ControllerContext:
    """What a controller may use besides the hardware: the URDF and a model built from it."""

    robot_description: Optional[str] = None
    _model: object = None

    def model(self):
        """The RobotModel (base → the description's tip link) of robot_description."""
        if self._model is None:
            if not self.robot_description:
                raise ControlError("this controller needs a robot model, but no robot_description was given")
            from modbot_description import RobotDescription
            from modbot_kdl.model import RobotModel
            robot = RobotDescription(self.robot_description)
            self._model = RobotModel.from_urdf(robot.urdf, tip_link=robot.tip)
        return self._model


class Controller:
    """Base class. Subclasses set ``claims`` in ``__init__`` and implement ``update``."""

    type_name = None                  # e.g. "modbot_control/JointStateController"

    def __init__(self, name, hw, params, context=None):
        self.name, self.hw, self.params = name, hw, dict(params)
        self.context = context or ControllerContext()
        self.claims: Dict[str, str] = {}       # joint -> command interface; empty for read-only ones

    # helpers for subclasses
    def param(self, key, default=None, required=False):
        if key not in self.params:
            if required:
                raise ControlError(f"controller '{self.name}': parameter '/{self.name}/{key}' is required")
            return default
        return self.params[key]

    def joint_list(self, key="joints"):
        joints = self.param(key, required=True)
        if isinstance(joints, str):
            joints = [joints]
        if not isinstance(joints, list) or not joints or not all(isinstance(j, str) for j in joints):
            raise ControlError(f"controller '{self.name}': '/{self.name}/{key}' must be a non-empty list of joint names")
        unknown = [j for j in joints if j not in self.hw.joints]
        if unknown:
            raise ControlError(f"controller '{self.name}': no joint {', '.join(unknown)} on this hardware "
                               f"(joints: {', '.join(self.hw.joint_names)})")
        if len(set(joints)) != len(joints):
            raise ControlError(f"controller '{self.name}': a joint is listed twice in '/{self.name}/{key}'")
        return joints

    # the real-time interface
    def starting(self, time):
        """Called in the cycle the controller starts, before its first update."""

    def update(self, time, period):
        """One control cycle."""

    def stopping(self, time):
        """Called in the cycle the controller stops."""


def read_params(path):
    """The controller parameters of a YAML file in the layout of ros_control's controllers.yaml
    (controller name → its parameters), as ``rosparam load`` reads them (its ``!degrees`` and
    ``!radians`` tags too; one document, no ``_ns``); a one-line ControlError naming the file when it
    cannot be read, decoded or parsed, or is not such a mapping."""
    import rosparam   # noqa: F401  (registers rosparam's !degrees / !radians tags with yaml's SafeLoader)
    from modbot_description import ConfigError
    from modbot_description.config import kind_of, read_yaml
    try:
        data = read_yaml(path)
    except ConfigError as e:
        raise ControlError(str(e)) from None
    if not isinstance(data, dict):
        raise ControlError(f"{path}: expected a mapping of controller names to their parameters, got {kind_of(data)}")
    for name in data:
        if not isinstance(name, str):
            raise ControlError(f"{path}: {name!r} is not a controller name (a string)")
    return data


REGISTRY: Dict[str, str] = {}        # type name -> "module:Class", filled by register()
CONTROLLER_PACKAGES = ("modbot_control",)     # packages a 'module:Class' type may name without being allowed


def register(type_name, target):
    REGISTRY[type_name] = target


def controller_class(type_name, packages=CONTROLLER_PACKAGES):
    """The class for a ``type`` parameter: a registered name, or ``python.module:Class`` of a module in
    one of ``packages``. The name is checked before anything is imported: loading a controller
    imports only code the manager's owner has allowed (``~controller_packages`` of the node)."""
    target = REGISTRY.get(type_name) if isinstance(type_name, str) else None
    if target is None:
        module_name, _, class_name = type_name.partition(":") if isinstance(type_name, str) else ("", "", "")
        if not (class_name.isidentifier() and all(p.isidentifier() for p in module_name.split("."))):
            known = ", ".join(sorted(REGISTRY))
            raise ControlError(f"unknown controller type '{type_name}'; known: {known}; or give 'python.module:Class'")
        package = module_name.split(".")[0]
        if package not in packages:
            raise ControlError(f"controller type '{type_name}': package '{package}' is not one controllers are "
                               f"loaded from ({', '.join(packages)}); add it to the controller manager's "
                               f"~controller_packages parameter")
        target = type_name
    module_name, _, class_name = target.partition(":")
    try:
        cls = getattr(importlib.import_module(module_name), class_name)
    except (ImportError, AttributeError) as e:
        raise ControlError(f"controller type '{type_name}': cannot load {target} ({e})") from None
    if not (isinstance(cls, type) and issubclass(cls, Controller)):
        raise ControlError(f"controller type '{type_name}': {target} is not a modbot_control Controller")
    return cls


def reload_libraries(type_names):
    """Re-import the modules of these controller types, with their package's other modules (their
    ROS adapters, the PID...), so that edited controller code takes effect at the next load. Each
    module is reloaded after those of the set that it imports from. Returns the module names."""
    names = {REGISTRY.get(t, t).partition(":")[0] for t in type_names}
    packages = {n.rpartition(".")[0] or n for n in names}
    modules = {m: sys.modules[m] for m in list(sys.modules)
               if m in names or any(m.startswith(p + ".") for p in packages)}

    def imports(module):
        for value in vars(module).values():
            source = value.__name__ if isinstance(value, types.ModuleType) else getattr(value, "__module__", None)
            if source in modules and source != module.__name__:
                yield source

    order, seen = [], set()

    def visit(name):
        if name not in seen:
            seen.add(name)
            for source in imports(modules[name]):
                visit(source)
            order.append(name)

    for name in sorted(modules):
        visit(name)
    for name in order:
        importlib.reload(modules[name])
    return order


for _name, _target in {
    "modbot_control/JointStateController": "modbot_control.controllers.joint_state:JointStateController",
    "modbot_control/JointGroupPositionController": "modbot_control.controllers.forward:JointGroupPositionController",
    "modbot_control/GripperServoController": "modbot_control.controllers.gripper_servo:GripperServoController",
    "effort_controllers/JointPositionController": "modbot_control.controllers.effort:JointPositionController",
    "effort_controllers/JointVelocityController": "modbot_control.controllers.effort:JointVelocityController",
    "effort_controllers/JointEffortController": "modbot_control.controllers.effort:JointEffortController",
    "modbot_control/JointTrajectoryController": "modbot_control.controllers.trajectory:JointTrajectoryController",
    "position_controllers/JointTrajectoryController":
        "modbot_control.controllers.trajectory:PositionJointTrajectoryController",
    "velocity_controllers/JointTrajectoryController":
        "modbot_control.controllers.trajectory:VelocityJointTrajectoryController",
    "effort_controllers/JointTrajectoryController":
        "modbot_control.controllers.trajectory:EffortJointTrajectoryController",
    # "JointTrajectoryController" in the name: rqt_joint_trajectory_controller lists controllers by that substring
    "modbot_control/ComputedTorqueJointTrajectoryController":
        "modbot_control.controllers.computed_torque:ComputedTorqueController",
}.items():
    register(_name, _target)
