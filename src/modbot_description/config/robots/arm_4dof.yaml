# arm_4dof: a 4-DOF assembly with the gripper, for the IK study of §7.1.1.
#
# thesis_3dof's first two axes, then two wrist axes; also the 4-DOF case of the payload analysis
# (§3.5.2). The thesis shows these assemblies only in figures: the twists are ours.
name: arm_4dof
base: {mount: top}
modules:
  - {type: active, twist_deg: -90}
  - {type: active, twist_deg: 180}
  - {type: active, twist_deg: -90}
  - {type: active, twist_deg: 90}
  - {type: gripper}
