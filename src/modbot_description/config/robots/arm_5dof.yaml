# arm_5dof: a 5-DOF assembly with the gripper, for the IK study of §7.1.1.
#
# A shoulder, two parallel elbow axes and two alternating wrist axes; also the 5-DOF case of the
# payload analysis (§3.5.3). The thesis shows these assemblies only in figures: the twists are ours.
name: arm_5dof
base: {mount: top}
modules:
  - {type: active, twist_deg: -90}
  - {type: active, twist_deg: 180}
  - {type: active, twist_deg: -90}
  - {type: active, twist_deg: 90}
  - {type: active, twist_deg: -90}
  - {type: gripper}
