# The paper's Reinforced Rectangular Structure (RRS): aluminium plate 1 x 300 x 500 mm with a
# solid 2 mm-radius leading-edge rod, held at the root near the leading edge.
# Frame: x from the leading edge aft, y from the root hinge out along the span, z up; SI units.
plate:
  chord: 0.300
  span: 0.500
  thickness: 0.001
material:
  youngs_modulus: 70.0e9
  shear_modulus: 26.0e9
  density: 2710.0
rod:
  radius: 0.002
  wall_thickness: null      # null: solid rod; a number [m]: a tube with that wall
mesh:
  span_elements: 25
  chord_elements: 15
support:                    # chordwise intervals [x_min, x_max] on the root edge y = 0 [m]
  clamped: [0.0, 0.0]       # leading-edge root point: rod root and plate corner, all DOF
  pinned: [0.0, 0.020]      # w = 0, rotations free (reproduces the paper's Table 1)
modes:
  count: 10
  damping: 0.07             # modal damping ratio: one value or one per mode
