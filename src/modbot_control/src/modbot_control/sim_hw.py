"""SimHW: the arm in pybullet, each joint driven by a model of its MX-64(2.0) (thesis §4.3.4, §5.2.1).

pybullet stands in for the thesis' Gazebo. A DIRECT client of its own loads the URDF with
``URDF_USE_INERTIA_FROM_FILE`` (pybullet would otherwise recompute inertias from the collision
shapes), gravity −9.81 m/s² along z, a fixed base at the world origin and a ``dt`` = 1 ms step.
The simulated masses are exactly the URDF's: links without ``<inertial>`` (``tool0``, ``tcp``),
which pybullet would give 1 kg, get mass 0; link damping (pybullet's default 0.04) is zero; the
built-in velocity motors are disabled, or rather keep only the joint's URDF ``friction`` as their
force limit (pybullet's way of modelling Coulomb joint friction); the URDF ``damping`` is applied
as −d·q̇. Joint limits of the URDF act as hard stops, as in Gazebo.

Arm joints (actuated joints with a ``<transmission>``) are driven through ``ServoModel``: the
active command interface selects the servo's operating mode — position → position mode,
velocity → velocity mode, effort → current mode with goal current = effort / K_t (this is how a
computed-torque controller's torques become MX-64(2.0) current commands). A joint without an
active interface has its servo's torque off. The servo torques are recomputed from the state at
every physics step (the servo's inner loop runs at the physics rate).

Armature: the rotor inertia reflected through the 200:1 gear, A = J_m r² (about 0.0028 kg·m²),
belongs to each joint's inertia, but pybullet cannot add inertia to a joint. The servo torque τ_s
(K_t·I, what ``effort`` reports) accelerates the rotor and the link; only τ_s − A·q̈ reaches the
link through the gear. SimHW solves that implicitly every step: with pybullet's own mass matrix
M(q) and bias torques h(q, q̇) (``calculateMassMatrix``, ``calculateInverseDynamics`` at q̈ = 0),

    q̈ = (M + A)⁻¹ (τ_s − d·q̇ − h),    τ_link = τ_s − A·q̈,

and applies τ_link, so pybullet's forward dynamics produce exactly the q̈ of the mass matrix
M + diag(A) — no lagged acceleration estimate. The dynamic model therefore matches the simulation
when it adds A·q̈ too: τ_s = RNEA(q, q̇, q̈) + A·q̈ + d·q̇ (``bench/sim_model_bench.py``, §7.1.4).
The solve uses the arm block of M with the gripper's finger joints held (they are, by their
position motors); contacts, hard stops and joint friction act through pybullet's constraint
solver and are outside this implicit step.

Gripper: a URDF tree cannot close the four-bar loops (§2.3.1), so the six passive finger joints
follow ``GripperKinematics.joint_angles`` of the servo angle under pybullet position motors. The
hardware offers one joint ``gripper_servo`` (position interface, the servo's 0–180° range in
rad). By virtual work the servo's power drives all six joints, τ_servo·ṡ = Σ τ_j q̇_j with
q̇_j = (∂q_j/∂s) ṡ, so ``effort`` reports τ_servo = Σ τ_j ∂q_j/∂s, the torque the servo would
need. Each joint motor gets an even share of the PowerHD 1201MG stall torque, |τ_j| ≤
τ_stall / (6·|∂q_j/∂s|) at the target, so the servo torque never exceeds the stall torque (a
conservative bound: a grasp loads the four finger-carrying joints and saturates at 2/3 of it).
Its position and velocity are the crank joints' (a measured angle, where the real gripper reports
its last command). Without an active command the fingers keep their last target, as the RC servo
keeps its last pulse; at start that is the open pose (§5.3.6). The four-bar is the shipped module
library's. One servo drives both fingers (§2.1.3): gear constraints keep the mirrored joints of
the two fingers equal, so a side load on a gripped object cannot open one finger while the other
closes (which would push the object off the gripper's centre). The finger links are
rubber-padded: lateral friction ``FINGER_FRICTION`` = 1.0 (Bullet
multiplies the two coefficients, so an object's ``friction`` is its friction on the fingers, as
on the ground), with friction anchors. With pybullet's default of 0.5 a box pinched by the
fingertips slips out: the tips press on its top edges at 12-45° below the horizontal, and such
a wedge holds only while the friction coefficient exceeds the tangent of its angle.

Objects: boxes, cylinders and spheres with pose, size, mass and friction rest on a static ground
plane at z = 0 of friction 1 (Bullet multiplies the two coefficients, so an object's ``friction``
is its friction coefficient on the ground). ``get_pose`` gives an object's true pose. An object
that would overlap the arm is refused, naming the links (Bullet would push the arm out of it).
A dynamic object may sleep, as in Bullet's deactivation: once it has moved slower than
``SLEEP_THRESHOLD`` for 2 s it is frozen until something touches it. Without that a box resting on
slopes creeps on (10–30 nm per 0.25 s, the solver's compliance, not physics), so an action that
starts later meets it elsewhere: the simulated cell would depend on when things happen (issue 18).

Stepping: the controller manager calls ``read`` → update → ``write`` and then ``advance(period)``,
which steps physics round(period/dt) times; ``sim_time`` is the simulated time for ``/clock``.
Not thread-safe: only the control loop's thread calls it (``sim_ros`` queues the ``/sim/*`` requests with
``ControllerManager.call_in_loop``).
"""
import math
import os
import tempfile
from operator import itemgetter

import numpy as np
import pybullet
from urdf_parser_py.urdf import URDF

from modbot_control.errors import ControlError
from modbot_control.robot_hw import JointHandle, JointLimits, RobotHW
from modbot_control.servo_model import MX64Params, ServoModel
from modbot_description import GripperKinematics, build_urdf, load_config, load_library
from modbot_description.acm import _quiet_stdout
from modbot_description.fourbar import FINGER_JOINTS

GRAVITY = (0.0, 0.0, -9.81)
DT = 0.001                             # s, the physics step
GRIPPER_JOINT = "gripper_servo"
SERVO_MODES = {"position": "position", "velocity": "velocity", "effort": "current"}
TRANSMISSION_INTERFACES = {
    "hardware_interface/PositionJointInterface": "position",
    "hardware_interface/VelocityJointInterface": "velocity",
    "hardware_interface/EffortJointInterface": "effort",
}
ACTUATED = ("revolute", "continuous", "prismatic")
SHAPES = {"box": ("x y z edge lengths", 3), "cylinder": ("radius and length", 2), "sphere": ("radius", 1)}
GROUND_FRICTION = 1.0
RATIO_STEP_DEG = 0.01             # finite-difference step of the four-bar ratios
RATIO_REUSE = 1e-6                # rad of servo angle within which the ratios are not solved again
FINGER_COUPLING_FORCE = 1000.0    # N·m: the fingers' mechanical coupling, far above any finger load
FINGER_FRICTION = 1.0             # the finger links' lateral friction (rubber pads; pybullet's default is 0.5)
OVERLAP_TOLERANCE = 1e-4          # m of penetration into the arm a spawned object may have (contact, not overlap)
SLEEP_THRESHOLD = 1e-3            # m/s and rad/s below which a resting object falls asleep (after Bullet's 2 s)


def _finite(x):
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


class SimHW(RobotHW):
    """The robot of a URDF string in pybullet with MX-64(2.0) servo models on its arm joints.

    >>> hw = SimHW.from_config("thesis_3dof")
    >>> hw.joint_names
    ['joint1', 'joint2', 'joint3', 'gripper_servo']
    >>> hw.close()

    ``gains``: servo gains in register units (``position_p``, ``velocity_i``, …) for every arm
    joint, or a dict joint → gains; unset gains keep ``servo_params.gains`` (config/mx64.yaml).
    """

    def __init__(self, urdf, gains=None, dt=DT, servo_params=None):
        if not (_finite(dt) and dt > 0):
            raise ControlError(f"physics step dt must be a positive number of seconds, got {dt!r}")
        try:
            robot = URDF.from_xml_string(urdf)
        except Exception as e:          # urdf_parser_py raises bare Exceptions
            raise ControlError(f"the URDF cannot be parsed: {e}") from None
        self.dt = dt
        self._steps = 0
        self._objects = {}
        self._connect(urdf)
        try:
            self._setup_body(robot)
            arm = self._arm_joints(robot)
            self._setup_servos(arm, gains, servo_params or MX64Params.load())
            handles = [JointHandle(j.name, self._interfaces[j.name], _limits(j)) for j in arm]
            self._setup_gripper(robot, handles)
            # one getJointStates per read: the arm, then the gripper's two cranks and six finger joints
            self._read_index = self._arm_index + (self._gripper["cranks"] + self._gripper["index"]
                                                  if self._gripper is not None else [])
            ground = self._call(pybullet.createCollisionShape, pybullet.GEOM_PLANE)
            self._ground = self._call(pybullet.createMultiBody, 0.0, ground)
            self._call(pybullet.changeDynamics, self._ground, -1, lateralFriction=GROUND_FRICTION)
        except BaseException:
            self.close()
            raise
        super().__init__(handles)
        self._read(0.0, 0.0)

    @classmethod
    def from_config(cls, name_or_path, **options):
        """SimHW of a modbot configuration (shipped name or YAML path)."""
        return cls(build_urdf(load_config(name_or_path)), **options)

    # construction
    def _call(self, function, *args, **kwargs):
        return function(*args, physicsClientId=self.client, **kwargs)

    def _connect(self, urdf):
        fd, path = tempfile.mkstemp(suffix=".urdf")
        try:
            with os.fdopen(fd, "w") as f:
                f.write(urdf)
            with _quiet_stdout():           # loadURDF prints warnings on stdout
                self.client = pybullet.connect(pybullet.DIRECT)
                if self.client < 0:
                    raise ControlError("pybullet: cannot open a DIRECT physics client")
                self.body = pybullet.loadURDF(path, useFixedBase=True, flags=pybullet.URDF_USE_INERTIA_FROM_FILE,
                                              physicsClientId=self.client)
        except pybullet.error as e:
            self.close()
            raise ControlError(f"pybullet cannot load the URDF: {e}") from None
        finally:
            os.unlink(path)
        self._call(pybullet.setGravity, *GRAVITY)
        self._call(pybullet.setTimeStep, self.dt)

    def _setup_body(self, robot):
        """Index the joints, make masses and damping the URDF's, disable the default motors."""
        links = robot.link_map
        self._joint_index, self._dofs, dof_names = {}, [], []
        for i in range(self._call(pybullet.getNumJoints, self.body)):
            info = self._call(pybullet.getJointInfo, self.body, i)
            name, child = info[1].decode(), info[12].decode()
            self._joint_index[name] = i
            if info[2] != pybullet.JOINT_FIXED:
                self._dofs.append(i)
                dof_names.append(name)
            inertial = links[child].inertial
            if inertial is None or not inertial.mass:
                self._call(pybullet.changeDynamics, self.body, i, mass=0.0, localInertiaDiagonal=(0.0, 0.0, 0.0))
        for i in [-1] + list(range(len(self._joint_index))):
            self._call(pybullet.changeDynamics, self.body, i, linearDamping=0.0, angularDamping=0.0, jointDamping=0.0)
        children = {}
        for j in robot.joints:
            children.setdefault(j.parent, []).append(j.child)

        def subtree_mass(link):
            inertial = links[link].inertial
            own = inertial.mass if inertial is not None and inertial.mass else 0.0
            return own + sum(subtree_mass(c) for c in children.get(link, ()))

        for j in robot.joints:
            if j.type in ACTUATED and subtree_mass(j.child) <= 0.0:
                raise ControlError(f"joint '{j.name}' moves no mass (no <inertial> beyond it): it cannot be simulated")
        friction = [_dynamics(robot.joint_map[n])[1] for n in dof_names]
        self._call(pybullet.setJointMotorControlArray, self.body, self._dofs, pybullet.VELOCITY_CONTROL,
                   targetVelocities=[0.0] * len(self._dofs), forces=friction)

    def _arm_joints(self, robot):
        """Actuated joints with a transmission, in URDF order, and the interfaces it lists."""
        self._interfaces = {}
        for t in robot.transmissions:
            for tj in getattr(t, "joints", []):
                offered = [TRANSMISSION_INTERFACES[h] for h in tj.hardwareInterfaces if h in TRANSMISSION_INTERFACES]
                if not offered:
                    raise ControlError(f"transmission '{t.name}': joint '{tj.name}' lists no position, velocity or "
                                       f"effort JointInterface")
                self._interfaces[tj.name] = tuple(i for i in SERVO_MODES if i in offered)
        arm = [j for j in robot.joints if j.type in ACTUATED and j.name in self._interfaces]
        if not arm:
            raise ControlError("the URDF has no actuated joint with a <transmission>: nothing to drive")
        return arm

    def _setup_servos(self, arm, gains, params):
        names = [j.name for j in arm]
        if gains is None:
            per_joint = {}
        elif isinstance(gains, dict) and gains and all(k in names for k in gains):
            per_joint = gains
        elif isinstance(gains, dict) and all(k in params.gains for k in gains):
            per_joint = {n: gains for n in names}
        else:
            raise ControlError(f"gains must map gain names ({', '.join(params.gains)}) to register values, or "
                               f"arm joints ({', '.join(names)}) to such maps; got {gains!r}")
        self._servos = []
        for n in names:
            unknown = set(per_joint.get(n, {})) - set(params.gains)
            if unknown:
                raise ControlError(f"joint '{n}': unknown servo gain(s) {', '.join(sorted(unknown))}")
            servo = ServoModel(params, "position", per_joint.get(n))
            servo.torque_enabled = False
            self._servos.append(servo)
        self._arm_names = names
        self._arm_index = [self._joint_index[n] for n in names]
        self._arm_dof = [self._dofs.index(i) for i in self._arm_index]
        self._armature = np.full(len(names), params.armature)
        self.armature = dict(zip(names, self._armature.tolist()))   # for model-based controllers
        self._damping = np.array([_dynamics(j)[0] for j in arm])
        self._torque_constant = params.torque_constant
        self._commands = [None] * len(names)
        self._servo_torque = np.zeros(len(names))
        pick = itemgetter(*self._arm_dof)           # a DOF-ordered sequence's arm entries, as a tuple
        self._pick_arm = pick if len(names) > 1 else lambda seq: (pick(seq),)
        self._armature_matrix = np.diag(self._armature)
        self._zero_dofs = [0.0] * len(self._dofs)

    def _setup_gripper(self, robot, handles):
        """The gripper servo joint, if the URDF has the gripper's six finger joints."""
        fingers = [FINGER_JOINTS[side][k] for side in FINGER_JOINTS for k in ("l2", "l3", "l4")]
        self._gripper = None
        if not all(f in robot.joint_map for f in fingers):
            return
        library = load_library().gripper
        lo, hi = (math.radians(a) for a in library.servo["range_deg"])
        stall = float(library.servo["stall_torque"])
        handles.append(JointHandle(GRIPPER_JOINT, ("position",), JointLimits(lo, hi, math.inf, stall)))
        kin = GripperKinematics(library.fourbar)
        self._gripper = {
            "kin": kin, "fingers": fingers, "index": [self._joint_index[f] for f in fingers],
            "velocity": [robot.joint_map[f].limit.velocity for f in fingers], "stall": stall,
            "cranks": [self._joint_index[FINGER_JOINTS[side]["l2"]] for side in FINGER_JOINTS],
            # servo angle (rad) per crank joint angle (rad): the servo maps linearly to the crank
            "crank_ratio": math.radians(kin.servo_closed - kin.servo_open) / (kin.crank_closed - kin.crank_open),
            "target": None, "ratios": (None, None),       # (servo angle, ∂q_j/∂s there)
        }
        for index in self._gripper["index"]:          # a finger joint's index is its child link's
            self._call(pybullet.changeDynamics, self.body, index, lateralFriction=FINGER_FRICTION, frictionAnchor=1)
        # one servo drives both fingers (thesis §2.1.3): the mirrored joints turn together
        for k in ("l2", "l3", "l4"):
            left, right = (self._joint_index[FINGER_JOINTS[side][k]] for side in ("left", "right"))
            gear = self._call(pybullet.createConstraint, self.body, left, self.body, right, pybullet.JOINT_GEAR,
                              [0, 0, 1], [0, 0, 0], [0, 0, 0])
            # pybullet's gear constraint holds q̇_left · ratio + q̇_right = 0 (checked): −1 keeps them equal
            self._call(pybullet.changeConstraint, gear, gearRatio=-1.0, maxForce=FINGER_COUPLING_FORCE, erp=0.5)
        self._set_gripper_target(math.radians(kin.servo_open))

    # the gripper's four-bar
    def _finger_ratios(self, servo):
        """∂q_j/∂s of the six finger joints at servo angle s (rad), by central differences; the last
        result again while s stays within RATIO_REUSE (a still gripper costs no four-bar solve)."""
        g = self._gripper
        at, ratios = g["ratios"]
        if at is not None and abs(servo - at) <= RATIO_REUSE:
            return ratios
        kin = g["kin"]
        s = min(max(math.degrees(servo), kin.servo_open), kin.servo_closed)
        a = max(s - RATIO_STEP_DEG, kin.servo_open)
        b = min(s + RATIO_STEP_DEG, kin.servo_closed)
        qa, qb = kin.joint_angles(a), kin.joint_angles(b)
        ratios = np.array([(qb[f] - qa[f]) / math.radians(b - a) for f in g["fingers"]])
        g["ratios"] = (servo, ratios)
        return ratios

    def _set_gripper_target(self, servo):
        g = self._gripper
        if g["target"] == servo:
            return
        angles = g["kin"].joint_angles(math.degrees(servo))
        forces = g["stall"] / (len(g["fingers"]) * np.maximum(np.abs(self._finger_ratios(servo)), 1e-9))
        for index, finger, force, velocity in zip(g["index"], g["fingers"], forces, g["velocity"]):
            self._call(pybullet.setJointMotorControl2, self.body, index, pybullet.POSITION_CONTROL,
                       targetPosition=angles[finger], force=float(force), maxVelocity=velocity)
        g["target"] = servo

    # the control loop
    def _read(self, time, period):
        states = self._call(pybullet.getJointStates, self.body, self._read_index)
        for name, (q, qd, _, _), tau in zip(self._arm_names, states, self._servo_torque.tolist()):
            j = self.joints[name]
            j.position, j.velocity, j.effort = q, qd, tau
        if self._gripper is not None:
            g = self._gripper
            n = len(self._arm_names)
            (a, va, _, _), (b, vb, _, _) = states[n:n + 2]
            j = self.joints[GRIPPER_JOINT]
            j.position = 0.5 * (a + b) * g["crank_ratio"] + math.radians(g["kin"].servo_open)
            j.velocity = 0.5 * (va + vb) * g["crank_ratio"]
            j.effort = float(np.dot([s[3] for s in states[n + 2:]], self._finger_ratios(j.position)))

    def _write(self, time, period):
        for k, name in enumerate(self._arm_names):
            j, servo = self.joints[name], self._servos[k]
            if j.active is None or j.active not in j.command:
                servo.torque_enabled = False
                self._commands[k] = None
                continue
            if servo.mode != SERVO_MODES[j.active] or not servo.torque_enabled:
                servo.set_mode(SERVO_MODES[j.active])
                servo.torque_enabled = True
            value = j.command[j.active]
            self._commands[k] = value / self._torque_constant if j.active == "effort" else value
        if self._gripper is not None:
            j = self.joints[GRIPPER_JOINT]
            if j.active == "position" and "position" in j.command:
                self._set_gripper_target(j.command["position"])

    def step(self):
        """Advance physics by one ``dt``: servo torques from the current state, armature implicit."""
        states = self._call(pybullet.getJointStates, self.body, self._dofs)
        q = [s[0] for s in states]
        qd = [s[1] for s in states]
        tau_s = self._servo_torque
        for k, (servo, command, d) in enumerate(zip(self._servos, self._commands, self._arm_dof)):
            tau_s[k] = servo.torque(0.0 if command is None else command, q[d], qd[d], self.dt)
        pick = self._pick_arm           # the arm block before any array: 36 of M's 144 numbers converted
        M = np.array(list(map(pick, pick(self._call(pybullet.calculateMassMatrix, self.body, q)))))
        h = np.array(pick(self._call(pybullet.calculateInverseDynamics, self.body, q, qd, self._zero_dofs)))
        tau = tau_s - self._damping * np.array(pick(qd))
        qdd = np.linalg.solve(M + self._armature_matrix, tau - h)
        self._call(pybullet.setJointMotorControlArray, self.body, self._arm_index, pybullet.TORQUE_CONTROL,
                   forces=(tau - self._armature * qdd).tolist())
        self._call(pybullet.stepSimulation)
        self._steps += 1

    def advance(self, period):
        """Step physics through one control period (an integer number of ``dt``)."""
        n = round(period / self.dt) if _finite(period) else 0
        if n < 1 or abs(n * self.dt - period) > 1e-9:
            raise ControlError(f"period {period!r} s is not a positive multiple of the physics step {self.dt} s")
        for _ in range(n):
            self.step()

    @property
    def sim_time(self):
        """Simulated time (s) since construction."""
        return self._steps * self.dt

    def reset_joints(self, positions):
        """Place joints at rest at the given positions (rad; ``gripper_servo`` moves the fingers)."""
        unknown = [n for n in positions if n not in self.joints]
        if unknown:
            raise ControlError(f"no joint {', '.join(unknown)} in this simulation "
                               f"(joints: {', '.join(self.joint_names)})")
        for name, value in positions.items():
            lim = self.joints[name].limits
            if not (_finite(value) and lim.lower <= value <= lim.upper):
                raise ControlError(f"joint '{name}': position {value!r} rad outside its limits "
                                   f"[{lim.lower}, {lim.upper}]")
        for name, value in positions.items():
            if name == GRIPPER_JOINT:
                angles = self._gripper["kin"].joint_angles(math.degrees(value))
                for index, finger in zip(self._gripper["index"], self._gripper["fingers"]):
                    self._call(pybullet.resetJointState, self.body, index, angles[finger], 0.0)
                self._gripper["target"] = None
                self._set_gripper_target(value)
            else:
                k = self._arm_names.index(name)
                self._call(pybullet.resetJointState, self.body, self._arm_index[k], float(value), 0.0)
                self._servos[k].set_mode(self._servos[k].mode)      # fresh integrators
                self._servo_torque[k] = 0.0
        self._read(self.sim_time, 0.0)

    # objects
    def spawn(self, name, shape, size, pose, mass, friction=0.5):
        """Add a rigid object: ``size`` box (x, y, z) | cylinder (radius, length) | sphere (radius) in m,
        ``pose`` ((x, y, z), (qx, qy, qz, qw)) of its centre, ``mass`` kg (0: static), lateral
        ``friction`` (Bullet's default 0.5). The cylinder's axis is its local z."""
        if not isinstance(name, str) or not name.strip():
            raise ControlError(f"an object needs a non-empty name, got {name!r}")
        if shape not in SHAPES:
            raise ControlError(f"object '{name}': unknown shape {shape!r}; allowed: {', '.join(SHAPES)}")
        what, count = SHAPES[shape]
        dims = [size] if _finite(size) else list(size) if isinstance(size, (list, tuple)) else None
        if dims is None or len(dims) != count or not all(_finite(d) and d > 0 for d in dims):
            raise ControlError(f"object '{name}': a {shape} needs size = {what} ({count} positive numbers, m), "
                               f"got {size!r}")
        if not (_finite(mass) and mass >= 0):
            raise ControlError(f"object '{name}': mass must be a finite number ≥ 0 kg (0 = static), got {mass!r}")
        if not (_finite(friction) and friction >= 0):
            raise ControlError(f"object '{name}': friction must be a finite number ≥ 0, got {friction!r}")
        position, orientation = _check_pose(name, pose)
        if name in self._objects:
            raise ControlError(f"an object named '{name}' exists already; remove it first or pick another name")
        if shape == "box":
            geometry = dict(shapeType=pybullet.GEOM_BOX, halfExtents=[0.5 * d for d in dims])
        elif shape == "cylinder":
            geometry = dict(shapeType=pybullet.GEOM_CYLINDER, radius=dims[0], height=dims[1])
        else:
            geometry = dict(shapeType=pybullet.GEOM_SPHERE, radius=dims[0])
        collision = self._call(pybullet.createCollisionShape, **geometry)
        overlap = self._overlap(collision, position, orientation)
        if overlap:
            self._call(pybullet.removeCollisionShape, collision)
            raise ControlError(f"object '{name}' would overlap the arm ({overlap}) and push it: place it clear "
                               f"of the arm")
        body = self._call(pybullet.createMultiBody, float(mass), collision, -1, position, orientation)
        self._call(pybullet.changeDynamics, body, -1, lateralFriction=float(friction),
                   linearDamping=0.0, angularDamping=0.0)
        if mass > 0:
            self._call(pybullet.changeDynamics, body, -1, activationState=pybullet.ACTIVATION_STATE_ENABLE_SLEEPING,
                       sleepThreshold=SLEEP_THRESHOLD)
        self._objects[name] = body

    def _overlap(self, collision, position, orientation):
        """The arm's links a collision shape at a pose would penetrate deeper than OVERLAP_TOLERANCE,
        with the deepest penetration ('' if none): a body spawned there would be pushed out through the arm."""
        depth = {}
        for p in self._call(pybullet.getClosestPoints, self.body, -1, 0.0, collisionShapeB=collision,
                            collisionShapePositionB=position, collisionShapeOrientationB=orientation):
            if p[8] < -OVERLAP_TOLERANCE:
                link = self._call(pybullet.getBodyInfo, self.body)[0] if p[3] < 0 else \
                    self._call(pybullet.getJointInfo, self.body, p[3])[12]
                depth[link.decode()] = max(depth.get(link.decode(), 0.0), -p[8])
        return ", ".join(f"{link} by {d * 1e3:.1f} mm" for link, d in sorted(depth.items()))

    def remove(self, name):
        if name not in self._objects:
            raise ControlError(self._unknown_object(name))
        self._call(pybullet.removeBody, self._objects.pop(name))

    def get_pose(self, name):
        """An object's true pose: ((x, y, z) m, (qx, qy, qz, qw)) in the world (= base_link)."""
        if name not in self._objects:
            raise ControlError(self._unknown_object(name))
        position, orientation = self._call(pybullet.getBasePositionAndOrientation, self._objects[name])
        return tuple(position), tuple(orientation)

    @property
    def objects(self):
        return sorted(self._objects)

    def _unknown_object(self, name):
        known = ", ".join(sorted(self._objects)) or "none"
        return f"no object named '{name}' in the simulation (objects: {known})"

    def close(self):
        """Disconnect the physics client (idempotent)."""
        client = getattr(self, "client", -1)
        if client >= 0 and pybullet.isConnected(physicsClientId=client):
            pybullet.disconnect(physicsClientId=client)
        self.client = -1


def _limits(joint):
    lim = joint.limit
    if lim is None:
        return JointLimits()
    continuous = joint.type == "continuous"
    return JointLimits(-math.inf if continuous or lim.lower is None else lim.lower,
                       math.inf if continuous or lim.upper is None else lim.upper,
                       math.inf if not lim.velocity else lim.velocity, math.inf if not lim.effort else lim.effort)


def _dynamics(joint):
    """(damping N·m·s/rad, friction N·m) of a URDF joint's <dynamics>, zero if absent."""
    d = joint.dynamics
    return (float(d.damping or 0.0), float(d.friction or 0.0)) if d is not None else (0.0, 0.0)


def _check_pose(name, pose):
    try:
        position, orientation = ([float(x) for x in part] for part in pose)
    except (TypeError, ValueError):
        position = orientation = None
    if (position is None or len(position) != 3 or len(orientation) != 4
            or not all(map(math.isfinite, position + orientation))):
        raise ControlError(f"object '{name}': pose must be ((x, y, z), (qx, qy, qz, qw)), got {pose!r}")
    norm = math.sqrt(sum(x * x for x in orientation))
    if norm < 1e-9:
        raise ControlError(f"object '{name}': the pose's quaternion is zero")
    return position, [x / norm for x in orientation]
