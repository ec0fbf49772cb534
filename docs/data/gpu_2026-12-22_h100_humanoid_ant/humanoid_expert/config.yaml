task: humanoid_expert
device: cuda:0
env:
  num_envs: 4096
  episode_length: 1000
  seed: 0
  capacity_check_interval: 200
  phase_cycle: 22
sim:
  timestep: 0.003
  decimation: 5
  cone: pyramidal
  impratio: 100.0
  iterations: 5
  ls_iterations: 10
  tolerance: 1.0e-08
  nconmax: null
  njmax: null
  capacity_headroom: 1.25
  cuda_graph: true
  graph_passes: true
  reset_refresh: kinematics
robot:
  name: humanoid
  model: robots/humanoid/humanoid.xml
  joint_names:
  - abdomen_y
  - abdomen_z
  - abdomen_x
  - right_hip_x
  - right_hip_z
  - right_hip_y
  - right_knee
  - left_hip_x
  - left_hip_z
  - left_hip_y
  - left_knee
  - right_shoulder1
  - right_shoulder2
  - right_elbow
  - left_shoulder1
  - left_shoulder2
  - left_elbow
  trunk_body: torso
  foot_touch_sensors:
  - left_foot_touch
  - right_foot_touch
  foot_geoms:
  - left_foot
  - right_foot
  standing_joint_pos:
  - 0.0
  - 0.0
  - 0.0
  - 0.0
  - 0.0
  - 0.0
  - 0.0
  - 0.0
  - 0.0
  - 0.0
  - 0.0
  - 0.0
  - 0.0
  - 0.0
  - 0.0
  - 0.0
  - 0.0
  standing_height: 1.4
  spawn_pos:
  - 0.0
  - 0.0
  - 0.0
robots: {}
init_state:
  joint_pos_noise: 0.01
  joint_vel_noise: 0.01
  height_noise: 0.01
  rpy_noise: 0.01
  yaw_range: 0.01
  lin_vel_noise: 0.01
  ang_vel_noise: 0.01
  from_demo_prob: 0.0
commands:
  speed: 0.0
  direction: 0.0
  any_direction: false
actions:
  type: torque
  prior: null
  full_action_weight: 0.1
  kp: 0.0
  kd: 0.0
  position_scale: 1.0
  reference_torques: null
  guidance_decay: 0.5
observations:
  policy:
    coordinates:
      func: coordinates
      robot: ''
      params:
        skip: 2
      scale: 1.0
      clip: null
      noise: 0.0
    dof_vel:
      func: dof_vel
      robot: ''
      params:
        model_order: true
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
  gait_contact: 1.0
monitor: []
terminations:
  unhealthy:
    func: base_height_outside
    robot: ''
    params:
      low: 1.0
      high: 2.0
style:
  demo: null
  scale: 1.0
randomization:
  friction_range: null
  push_vel: 0.0
runner:
  num_steps_per_env: 24
  max_iterations: 3000
  save_interval: 50
  hidden_dims:
  - 512
  - 512
  activation: elu
  obs_normalization: true
  init_std: 1.0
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
  tf32_matmul: false
eval:
  num_envs: 256
  at:
  - 0.1
  - 0.25
  - 0.5
  - 1.0
  every: 100
  seed_offset: 10000
