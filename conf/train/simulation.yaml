# Shared by every noise level and both scene variants: scene, controller, task, expert.
# The contact and inertial values that tell the variants apart live in scene/<variant>.yaml.
# Typed and validated by bimanual/config.py (the schema); change numbers here.
scene:
  physics:
    timestep: 0.003
    n_substeps: 3
    solver: Newton
    impratio: 10.0
    iterations: 100
    ls_iterations: 50
    noslip_iterations: 0
    gravity: [0.0, 0.0, -9.81]
  torso: {column_height: 0.51, column_radius: 0.09, mass: 20.0, armature: 0.1}
  arm:
    base_pos_right: [0.15, 0.0, 0.447889]
    base_pitch: 0.785398
    link_offsets:
    - [0.0, 0.0, 0.0213]
    - [-0.0663, 0.0, 0.0679]
    - [-0.008, 0.0, 0.425]
    - [0.0173, 0.0, 0.3922]
    - [-0.05325, 0.0, 0.04165]
    - [-0.04165, 0.0, 0.05305]
    link_rotations:
    - [0.0, 0.0, 3.14159265]
    - [0.5, 0.0, 0.0]
    - [2.2, 0.0, 0.0]
    - [-1.1, 0.0, 0.0]
    - [0.0, 0.0, 0.8]
    - [0.0, 0.0, 0.0]
    joint_axes:
    - [0.0, 0.0, 1.0]
    - [-1.0, 0.0, 0.0]
    - [1.0, 0.0, 0.0]
    - [-1.0, 0.0, 0.0]
    - [0.0, 0.0, 1.0]
    - [-1.0, 0.0, 0.0]
    link_masses: [3.7, 8.393, 2.275, 1.219, 1.219, 0.1879]
    link_radii: [0.06, 0.054, 0.04, 0.035, 0.035, 0.032]
    joint_range: 6.28319
    armature: 0.1
    joint_damping: 0.0
  gripper:
    stroke: 0.085
    pad_half_size: [0.011, 0.003175, 0.01875]
    flange_to_pad_centre: 0.15
    body_radius: 0.035
    body_length: 0.09
    finger_damping: 5.0
    close_force: 20.0
    open_force: -10.0
    max_force: 60.0
  peg_adapter:
    pos: [0.1, 0.7, 0.0]
    yaw_deg: 90.0
    plate_size: [0.23, 0.7, 0.005]
    stand_radius: 0.0125
    stand_height: 0.02
    pin_radius: 0.005
    pin_shank: 0.02
    chamfer_radius: 0.00375
    chamfer_height: 0.0025
    tip_height: 0.0015
    pin_segments: 32
    pin_xy:
    - [0.0925, 0.13]
    - [0.0925, -0.13]
    - [-0.0925, 0.33]
    - [-0.0925, -0.33]
  hole_adapter:
    bar_size: [0.15, 0.7, 0.013]
    handle_size: [0.09, 0.01, 0.05]
    handle_z: 0.01
    handle_y_right: -0.175
    handle_y_left: 0.325
    flap_size: [0.04, 0.04, 0.005]
    hole_shape: box_ring   # box_ring: 16 boxes around the hole | prisms: the reference's 32-gon profile (docs/task.md)
    hole_radius: 0.0055
    ring_pieces: 16
    ring_outer_radius: 0.01
    hole_xy:
    - [0.0925, 0.13]
    - [0.0925, -0.13]
    - [-0.0925, 0.33]
    - [-0.0925, -0.33]
  render_width: 320
  render_height: 240
controller:
  kp: 20.0
  kv: 10.0
  ko: 20.0
  axis_stiffness: [1.0, 2.0, 3.0]
  max_lin_vel: 0.15
  max_ang_vel: 2.0
  admittance_gain: 0.01
  joint_damping: 10.0
  nullspace_damping: 30.0
  singular_eps: 1.0e-06
task:
  train_horizon: 1600
  eval_horizon: 2400
  ewma_alpha: 0.05
  start:
    x_range: [0.57, 0.74]
    y_range: [0.22, 0.27]
    yaw_deg_range: [50.0, 80.0]
    lift_base: 0.27
    lift_extra: 0.08
  pickup: {grasp_y_left: 0.325, grasp_y_right: -0.175, approach_height: 0.3, grasp_height: 0.188, hover_height: 0.3,
    open_time: 0.1, squeeze_time: 0.6, waypoint_min_steps: 25, waypoint_tolerance: 0.01, waypoint_rot_tolerance: 0.1,
    waypoint_velocity_tolerance: 0.02, waypoint_max_time: 8.0, transfer_max_time: 12.0, transfer_speed: 0.12}
  reward: {pos_scale: 10.0, quat_scale: 10.0, time_penalty: 1.0, success_bonus: 100.0}
  success:
    points:
    - [-0.0925, 0.33]
    - [-0.0925, -0.33]
    seated_dz: 0.025
    tol_xy: 0.002
    tol_z: 0.0005
    hover_pos_tol: 0.02
    hover_rot_tol: 0.05
    min_time: 0.5
expert:
  path: {p: 50.0, i: 0.5, d: 5.0, integral_clamp: 0.5}
  insert: {p: 10.0, i: 0.01, d: 0.5, integral_clamp: 0.5}
  insert_pre_gain: [10.0, 10.0, 1.0]
  insert_rot_i: 0.0
  insert_rot_clamp: 0.2
num_start_states: 8
cache_dir: data/start_states
