task: h1_expert
device: cuda:0
env:
  num_envs: 4096
  episode_length: 1000
  seed: 0
  capacity_check_interval: 200
  phase_cycle: 80
sim:
  timestep: 0.002
  decimation: 5
  cone: elliptic
  impratio: 100.0
  iterations: 5
  ls_iterations: 10
  tolerance: 1.0e-08
  nconmax: null
  njmax: null
  capacity_headroom: 1.25
  cuda_graph: true
  reset_refresh: kinematics
robot:
  name: h1
  model: robots/h1/h1.xml
  joint_names:
  - left_hip_yaw
  - left_hip_roll
  - left_hip_pitch
  - left_knee
  - left_ankle
  - right_hip_yaw
  - right_hip_roll
  - right_hip_pitch
  - right_knee
  - right_ankle
  - torso
  trunk_body: pelvis
  foot_touch_sensors:
  - left_foot_touch
  - right_foot_touch
  foot_geoms:
  - left_foot
  - right_foot
  standing_joint_pos:
  - 0.0
  - 0.0
  - -0.1
  - 0.4
  - -0.3
  - 0.0
  - 0.0
  - -0.1
  - 0.4
  - -0.3
  - 0.0
  standing_height: 1.024
  spawn_pos:
  - 0.0
  - 0.0
  - 0.0
robots: {}
init_state:
  joint_pos_noise: 0.05
  joint_vel_noise: 0.05
  height_noise: 0.0
  rpy_noise: 0.02
  yaw_range: 0.0
  lin_vel_noise: 0.05
  ang_vel_noise: 0.05
  from_demo_prob: 0.0
commands:
  speed: 1.25
  direction: 0.0
  any_direction: false
actions:
  type: position
  prior: null
  full_action_weight: 0.1
  kp:
  - 150.0
  - 150.0
  - 200.0
  - 250.0
  - 40.0
  - 150.0
  - 150.0
  - 200.0
  - 250.0
  - 40.0
  - 300.0
  kd:
  - 3.0
  - 3.0
  - 4.0
  - 5.0
  - 2.0
  - 3.0
  - 3.0
  - 4.0
  - 5.0
  - 2.0
  - 6.0
  position_scale: 0.5
  reference_torques: null
  guidance_decay: 0.5
observations:
  policy:
    base_height:
      func: base_height
      robot: ''
      params: {}
      scale: 1.0
      clip: null
      noise: 0.0
    base_quat:
      func: base_quat
      robot: ''
      params: {}
      scale: 1.0
      clip: null
      noise: 0.0
    joint_pos:
      func: joint_pos_rel
      robot: ''
      params: {}
      scale: 1.0
      clip: null
      noise: 0.0
    dof_vel:
      func: dof_vel
      robot: ''
      params: {}
      scale: 1.0
      clip: null
      noise: 0.0
    command:
      func: command_velocity
      robot: ''
      params: {}
      scale: 1.0
      clip: null
      noise: 0.0
    phase:
      func: phase
      robot: ''
      params: {}
      scale: 1.0
      clip: null
      noise: 0.0
  privileged:
    foot_forces:
      func: foot_contact_forces
      robot: ''
      params: {}
      scale: 1.0
      clip: null
      noise: 0.0
  clip: 100.0
rewards:
  task: 1.0
  alive: 0.3
  gait_contact: 0.4
  swing_height: -20.0
  upright: 0.3
  lateral_motion: -0.5
  pelvis_height: -10.0
  hip_yaw_roll_l2: -1.0
  action_rate: -0.01
  joint_vel_l2: -0.001
monitor: []
terminations:
  pelvis_height:
    func: base_height_outside
    robot: ''
    params:
      low: 0.724
      high: 1.124
  pelvis_tilted:
    func: base_rpy_outside
    robot: ''
    params:
      roll:
      - -0.2617993877991494
      - 0.3839724354387525
      pitch:
      - -0.2617993877991494
      - 0.6981317007977318
      max_yaw: 0.3839724354387525
style:
  demo: null
  scale: 1.0
randomization:
  friction_range: null
  push_vel: 0.0
runner:
  num_steps_per_env: 24
  max_iterations: 2659
  save_interval: 50
  hidden_dims:
  - 512
  - 256
  - 128
  activation: elu
  obs_normalization: true
  init_std: 0.4
  learning_rate: 0.001
  schedule: adaptive
  desired_kl: 0.01
  num_learning_epochs: 5
  num_mini_batches: 4
  clip_param: 0.2
  gamma: 0.99
  lam: 0.95
  entropy_coef: 0.005
  value_loss_coef: 1.0
  max_grad_norm: 1.0
  init_at_random_ep_len: true
  sync_free_update: false
  graph_update: true
eval:
  num_envs: 256
  at:
  - 0.1
  - 0.25
  - 0.5
  - 1.0
  every: 100
  seed_offset: 10000
