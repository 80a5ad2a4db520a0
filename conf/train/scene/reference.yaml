# @package env.scene
# The default scene: the contact and inertial values of the authors' reference implementation,
# wherever they decide how forgiving the grasp and the insertion are. The grasp barely turns
# (torsional friction 0.9 / 1.8), the peg adapter is a free 1 kg body on the floor.
# `scene=realistic` keeps a physically plausible grasp instead. Values the reference has that
# this scene cannot take over are listed, with their reasons, in docs/task.md.
variant: reference
physics:
  cone: pyramidal
  tolerance: 1.0e-10
gripper:
  # below the wrist sensor: 0.16 kg, as the reference's 2F-85 subtree (0.158 kg); most of it
  # in the fingers (lighter ones let the right arm's soft pads lose the handle in the lift)
  body_mass: 0.058
  finger_mass: 0.05
  pad_contact:
    left: {friction: [1.8, 1.8, 10.0], condim: 4, solref: [0.004, 1.0], solimp: [0.95, 0.99, 0.001, 0.5, 2.0]}
    right: {friction: [0.8, 0.8, 10.0], condim: 4, solref: [0.01, 1.0], solimp: [0.99, 0.99, 0.01, 0.5, 2.0]}
peg_adapter:
  # pins, stands and plate: MuJoCo's default contact values
  contact: {friction: [1.0, 0.005, 0.0001], condim: 3, solref: [0.02, 1.0], solimp: [0.9, 0.95, 0.001, 0.5, 2.0]}
  free: true
  mass: 1.0
  inertia: [0.1, 0.1, 0.1]
hole_adapter:
  mass: 0.1132
  inertia: [0.005, 0.005, 0.005]
  com: [0.0, 0.0, 0.0]  # the centre of the bar's bottom face
  contact: {friction: [0.9, 0.9, 10.0], condim: 4, solref: [0.01, 1.0], solimp: [0.99, 0.99, 0.01, 0.5, 2.0]}
  hole_contact: {friction: [1.0, 0.005, 0.0001], condim: 3, solref: [0.02, 1.0], solimp: [0.9, 0.95, 0.001, 0.5, 2.0]}
