# @package env.scene
# A physically plausible grasp (a variant the paper did not study, harder than the reference's):
# rubber-like pads with little torsional friction, the plastic bar's own inertia, a heavier
# gripper below the wrist sensor and the peg adapter welded to the world.
variant: realistic
physics:
  cone: elliptic
  tolerance: 1.0e-08
gripper:
  body_mass: 0.6
  finger_mass: 0.05
  pad_contact:
    left: {friction: [1.0, 0.02, 0.001], condim: 4, solref: [0.005, 1.0], solimp: [0.95, 0.99, 0.001, 0.5, 2.0]}
    right: {friction: [1.0, 0.02, 0.001], condim: 4, solref: [0.005, 1.0], solimp: [0.95, 0.99, 0.001, 0.5, 2.0]}
peg_adapter:
  contact: {friction: [0.5, 0.005, 0.0001], condim: 3, solref: [0.02, 1.0], solimp: [0.9, 0.95, 0.001, 0.5, 2.0]}
  free: false
  mass: 1.0
  inertia: [0.1, 0.1, 0.1]
hole_adapter:
  mass: 0.113
  inertia: null  # a solid bar about its centre
  com: null
  contact: {friction: [0.5, 0.005, 0.0001], condim: 3, solref: [0.005, 1.0], solimp: [0.9, 0.95, 0.001, 0.5, 2.0]}
  hole_contact: {friction: [0.5, 0.005, 0.0001], condim: 3, solref: [0.005, 1.0], solimp: [0.9, 0.95, 0.001, 0.5, 2.0]}
