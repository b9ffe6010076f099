# thesis_3dof: the 3-DOF arm of Fig. 3.1 / Table 3.1, with the gripper.
#
# The experimental setup of Fig. 6.9: base module (top mount), three active modules with
# couplings at -90°, 180°, 180°, and the gripper module. tool0 at q = 0 is at (0.336, 0, 0.427) m
# in base_link.
name: thesis_3dof
base: {mount: top}
modules:
  - {type: active, twist_deg: -90}
  - {type: active, twist_deg: 180}
  - {type: active, twist_deg: 180}
  - {type: gripper}
