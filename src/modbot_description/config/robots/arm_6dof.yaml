# arm_6dof: a 6-DOF assembly with the gripper, for the IK study of §7.1.1.
#
# Three positioning and three alternating wrist axes (Table 7.1's 6-DOF column). The thesis shows
# these assemblies only in figures: the twists are ours.
name: arm_6dof
base: {mount: top}
modules:
  - {type: active, twist_deg: -90}
  - {type: active, twist_deg: 180}
  - {type: active, twist_deg: -90}
  - {type: active, twist_deg: 90}
  - {type: active, twist_deg: -90}
  - {type: active, twist_deg: 90}
  - {type: gripper}
