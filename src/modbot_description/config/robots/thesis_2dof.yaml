# thesis_2dof: the R-R design study of §2.3.2 at its optimum (free twist, no gripper).
#
# Fig. 2.10 / Table 2.2 with alpha1 = 1.79 rad (not on the coupling's 30° grid, hence free_twist),
# d1 = 0.4454 m, d2 = 0.0521 m, and d3 = 0.04131 m, alpha2 = -pi of eq. 2.60. A design study, not a
# robot that the shipped modules can be bolted into.
name: thesis_2dof
free_twist: true
base: {mount: top}
modules:
  - {type: active, twist_deg: 102.55944532}   # alpha1 = 1.79 rad
  - {type: active, twist_deg: 180}            # alpha2 = -pi (DH angles are kept in (-180°, 180°])
structural_overrides: {d1: 0.4454, d2: 0.0521, d3: 0.04131}
