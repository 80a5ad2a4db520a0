demos: 200
seed: 0
threads: 1
device: auto
precision: '32'
progress: false
stop_after_evals: 0
checkpoint_every: 0
run_tag: ''
study: null
trial: null
data:
  root: data/datasets
  originals: data/original
  generate_if_missing: true
  generate_n: 200
  generate_n_val: 50
  workers: 2
  lock_timeout_s: 7200
  max_attempts: null
eval:
  num_evals: 3
  rollouts: 10
  workers: 1
  policy_block: 10
  validation: true
  val_rows: 64
  starts: train
  horizon: 2400
  train_horizon: 1600
  other_mode: true
  save_best_rollouts: true
  save_all_rollouts: false
  video: false
algo:
  name: ibc
  batch_size: 64
  lr: 0.0001
  lr_decay: 0.99
  lr_decay_steps: 100
  depth: 4
  width: 256
  activation: relu
  dropout: 0.0
  obs_history: 2
  counter_examples: 16
  langevin_steps: 100
  langevin_step_init: 0.1
  langevin_step_final: 1.0e-05
  langevin_power: 2.0
  langevin_delta_clip: 0.1
  langevin_noise: 1.0
  uniform_margin: 0.05
  grad_penalty_weight: 1.0
  grad_penalty_margin: 1.0
  inference_samples: 16
  inference_langevin_steps: null
  temperature: 1.0
  log_every: 100
  iterations: 1500
budget: cpu
logger:
  backends:
  - csv
  - tensorboard
  - wandb
  project: bimanual
env:
  scene:
    physics:
      timestep: 0.003
      n_substeps: 3
      solver: Newton
      impratio: 10.0
      iterations: 100
      ls_iterations: 50
      noslip_iterations: 0
      gravity:
      - 0.0
      - 0.0
      - -9.81
      cone: pyramidal
      tolerance: 1.0e-10
    torso:
      column_height: 0.51
      column_radius: 0.09
      mass: 20.0
      armature: 0.1
    arm:
      base_pos_right:
      - 0.15
      - 0.0
      - 0.447889
      base_pitch: 0.785398
      link_offsets:
      - - 0.0
        - 0.0
        - 0.0213
      - - -0.0663
        - 0.0
        - 0.0679
      - - -0.008
        - 0.0
        - 0.425
      - - 0.0173
        - 0.0
        - 0.3922
      - - -0.05325
        - 0.0
        - 0.04165
      - - -0.04165
        - 0.0
        - 0.05305
      link_rotations:
      - - 0.0
        - 0.0
        - 3.14159265
      - - 0.5
        - 0.0
        - 0.0
      - - 2.2
        - 0.0
        - 0.0
      - - -1.1
        - 0.0
        - 0.0
      - - 0.0
        - 0.0
        - 0.8
      - - 0.0
        - 0.0
        - 0.0
      joint_axes:
      - - 0.0
        - 0.0
        - 1.0
      - - -1.0
        - 0.0
        - 0.0
      - - 1.0
        - 0.0
        - 0.0
      - - -1.0
        - 0.0
        - 0.0
      - - 0.0
        - 0.0
        - 1.0
      - - -1.0
        - 0.0
        - 0.0
      link_masses:
      - 3.7
      - 8.393
      - 2.275
      - 1.219
      - 1.219
      - 0.1879
      link_radii:
      - 0.06
      - 0.054
      - 0.04
      - 0.035
      - 0.035
      - 0.032
      joint_range: 6.28319
      armature: 0.1
      joint_damping: 0.0
    gripper:
      stroke: 0.085
      pad_half_size:
      - 0.011
      - 0.003175
      - 0.01875
      flange_to_pad_centre: 0.15
      body_radius: 0.035
      body_length: 0.09
      finger_damping: 5.0
      close_force: 20.0
      open_force: -10.0
      max_force: 60.0
      body_mass: 0.058
      finger_mass: 0.05
      pad_contact:
        left:
          friction:
          - 1.8
          - 1.8
          - 10.0
          condim: 4
          solref:
          - 0.004
          - 1.0
          solimp:
          - 0.95
          - 0.99
          - 0.001
          - 0.5
          - 2.0
        right:
          friction:
          - 0.8
          - 0.8
          - 10.0
          condim: 4
          solref:
          - 0.01
          - 1.0
          solimp:
          - 0.99
          - 0.99
          - 0.01
          - 0.5
          - 2.0
    peg_adapter:
      pos:
      - 0.1
      - 0.7
      - 0.0
      yaw_deg: 90.0
      plate_size:
      - 0.23
      - 0.7
      - 0.005
      stand_radius: 0.0125
      stand_height: 0.02
      pin_radius: 0.005
      pin_shank: 0.02
      chamfer_radius: 0.00375
      chamfer_height: 0.0025
      tip_height: 0.0015
      pin_segments: 32
      pin_xy:
      - - 0.0925
        - 0.13
      - - 0.0925
        - -0.13
      - - -0.0925
        - 0.33
      - - -0.0925
        - -0.33
      contact:
        friction:
        - 1.0
        - 0.005
        - 0.0001
        condim: 3
        solref:
        - 0.02
        - 1.0
        solimp:
        - 0.9
        - 0.95
        - 0.001
        - 0.5
        - 2.0
      free: true
      mass: 1.0
      inertia:
      - 0.1
      - 0.1
      - 0.1
    hole_adapter:
      bar_size:
      - 0.15
      - 0.7
      - 0.013
      handle_size:
      - 0.09
      - 0.01
      - 0.05
      handle_z: 0.01
      handle_y_right: -0.175
      handle_y_left: 0.325
      flap_size:
      - 0.04
      - 0.04
      - 0.005
      hole_shape: box_ring
      hole_radius: 0.0055
      ring_pieces: 16
      ring_outer_radius: 0.01
      hole_xy:
      - - 0.0925
        - 0.13
      - - 0.0925
        - -0.13
      - - -0.0925
        - 0.33
      - - -0.0925
        - -0.33
      mass: 0.1132
      inertia:
      - 0.005
      - 0.005
      - 0.005
      com:
      - 0.0
      - 0.0
      - 0.0
      contact:
        friction:
        - 0.9
        - 0.9
        - 10.0
        condim: 4
        solref:
        - 0.01
        - 1.0
        solimp:
        - 0.99
        - 0.99
        - 0.01
        - 0.5
        - 2.0
      hole_contact:
        friction:
        - 1.0
        - 0.005
        - 0.0001
        condim: 3
        solref:
        - 0.02
        - 1.0
        solimp:
        - 0.9
        - 0.95
        - 0.001
        - 0.5
        - 2.0
    render_width: 320
    render_height: 240
    variant: reference
  controller:
    kp: 20.0
    kv: 10.0
    ko: 20.0
    axis_stiffness:
    - 1.0
    - 2.0
    - 3.0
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
      x_range:
      - 0.57
      - 0.74
      y_range:
      - 0.22
      - 0.27
      yaw_deg_range:
      - 50.0
      - 80.0
      lift_base: 0.27
      lift_extra: 0.08
    pickup:
      grasp_y_left: 0.325
      grasp_y_right: -0.175
      approach_height: 0.3
      grasp_height: 0.188
      hover_height: 0.3
      open_time: 0.1
      squeeze_time: 0.6
      waypoint_min_steps: 25
      waypoint_tolerance: 0.01
      waypoint_rot_tolerance: 0.1
      waypoint_velocity_tolerance: 0.02
      waypoint_max_time: 8.0
      transfer_max_time: 12.0
      transfer_speed: 0.12
    reward:
      pos_scale: 10.0
      quat_scale: 10.0
      time_penalty: 1.0
      success_bonus: 100.0
    success:
      points:
      - - -0.0925
        - 0.33
      - - -0.0925
        - -0.33
      seated_dz: 0.025
      tol_xy: 0.002
      tol_z: 0.0005
      hover_pos_tol: 0.02
      hover_rot_tol: 0.05
      min_time: 0.5
  expert:
    path:
      p: 50.0
      i: 0.5
      d: 5.0
      integral_clamp: 0.5
    insert:
      p: 10.0
      i: 0.01
      d: 0.5
      integral_clamp: 0.5
    insert_pre_gain:
    - 10.0
    - 10.0
    - 1.0
    insert_rot_i: 0.0
    insert_rot_clamp: 0.2
  num_start_states: 8
  cache_dir: data/start_states
  name: zero_noise
  noise:
    action:
      rpy_deg: 0.0
      scale:
      - 1.0
      - 1.0
      bias: 0.0
    observation:
      rpy_deg: 0.0
      scale:
      - 1.0
      - 1.0
      bias: 0.0
      force_scale:
      - 1.0
      - 1.0
      force_bias: 0.0
      torque_scale:
      - 1.0
      - 1.0
      torque_bias: 0.0
    bias_per_episode: false
    strong_grip: false
    strong_grip_factor: 1.5
