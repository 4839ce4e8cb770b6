# ballbotnav built-in defaults, one section per part of the pipeline.
# A config file may override any subset of these keys; command-line flags
# override the file. Units are in the key names or in docs/configuration.md.
# Regenerate with: python -m ballbotnav.stages.settings > configs/default.yaml
model:
  ball_radius_m: 0.1058
  ball_mass_kg: 2.44
  ball_inertia_kgm2: 0.0174
  body_mass_kg: 51.66
  body_inertia_xx_kgm2: 12.59
  body_inertia_yy_kgm2: 12.48
  body_inertia_zz_kgm2: 0.66
  com_height_m: 0.69
  gravity_m_s2: 9.81
  coulomb_friction_nm: 3.82
  viscous_friction_nms: 3.68
  coulomb_smoothing_rad_s: 0.02
  inner_loop_rate_hz: 500.0
  balancing_lean_limit_deg: 10.0
  primitive_lean_limit_deg: 5.0
  trim_speed_limit_m_s: 0.5
  footprint_radius_m: 0.25
balancing:
  q_diag: [1.0, 1.0, 1.0, 1.0]
  r_weight: 1.0
  torque_limit_nm: null
primitives:
  distance_parameter_m: 0.5
  lean_bound_deg: null
  rest_duration_s: 1.0
  friction_in_torque: false
  planner:
    intervals_per_second: 10.0
    min_intervals: 16
    interval_multiple: 4
    samples_per_interval: 16
    tracking_weight: 10000.0
    velocity_tracking_weight: 100.0
    acceleration_tracking_weight: 0.0
    lean_weight: 0.0
    lean_rate_weight: 1.0
    lean_acceleration_weight: 0.1
    lean_jerk_weight: 0.01
    end_conditions: smooth
    snap_weight: 0.0001
    max_iterations: 300
    tolerance: 1.0e-09
    max_residual_ratio: 0.001
    expand: false
    warm_start: false
  primitives:
  - name: rest
    role: trim
    steps: [0, 0]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: null
    divisor: 1
  - name: cruise_x_slow
    role: trim
    steps: [1, 0]
    start_velocity: [0.25, 0.0]
    end_velocity: [0.25, 0.0]
    duration_s: null
    divisor: 1
  - name: cruise_x_fast
    role: trim
    steps: [1, 0]
    start_velocity: [0.5, 0.0]
    end_velocity: [0.5, 0.0]
    duration_s: null
    divisor: 1
  - name: cruise_diag_slow
    role: trim
    steps: [1, 1]
    start_velocity: [0.1767766952966369, 0.1767766952966369]
    end_velocity: [0.1767766952966369, 0.1767766952966369]
    duration_s: null
    divisor: 1
  - name: cruise_diag_fast
    role: trim
    steps: [1, 1]
    start_velocity: [0.3535533905932738, 0.3535533905932738]
    end_velocity: [0.3535533905932738, 0.3535533905932738]
    duration_s: null
    divisor: 1
  - name: move_x1
    role: maneuver
    steps: [1, 0]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 2.5
    divisor: 1
  - name: move_x2
    role: maneuver
    steps: [2, 0]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 3.5
    divisor: 1
  - name: move_x3
    role: maneuver
    steps: [3, 0]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 4.5
    divisor: 1
  - name: move_diag1
    role: maneuver
    steps: [1, 1]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 3.0
    divisor: 1
  - name: move_diag2
    role: maneuver
    steps: [2, 2]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 4.5
    divisor: 1
  - name: move_knight_x
    role: maneuver
    steps: [2, 1]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 3.5
    divisor: 1
  - name: move_knight_y
    role: maneuver
    steps: [1, 2]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 3.5
    divisor: 1
  - name: bridge_x_half
    role: maneuver
    steps: [1, 0]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 2.0
    divisor: 2
  - name: bridge_x_quarter
    role: maneuver
    steps: [1, 0]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 1.5
    divisor: 4
  - name: bridge_diag_half
    role: maneuver
    steps: [1, 1]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 2.25
    divisor: 2
  - name: bridge_diag_quarter
    role: maneuver
    steps: [1, 1]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 1.75
    divisor: 4
  - name: bridge_x_eighth
    role: maneuver
    steps: [1, 0]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 1.25
    divisor: 8
  - name: bridge_diag_eighth
    role: maneuver
    steps: [1, 1]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 1.4
    divisor: 8
  - name: bridge_x_sixteenth
    role: maneuver
    steps: [1, 0]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 1.0
    divisor: 16
  - name: bridge_diag_sixteenth
    role: maneuver
    steps: [1, 1]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 1.15
    divisor: 16
  - name: start_x_slow
    role: maneuver
    steps: [1, 0]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.25, 0.0]
    duration_s: 4.0
    divisor: 1
  - name: start_x_fast
    role: maneuver
    steps: [2, 0]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.5, 0.0]
    duration_s: 4.0
    divisor: 1
  - name: start_diag_slow
    role: maneuver
    steps: [1, 1]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.1767766952966369, 0.1767766952966369]
    duration_s: 5.656854249492381
    divisor: 1
  - name: start_diag_fast
    role: maneuver
    steps: [1, 1]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.3535533905932738, 0.3535533905932738]
    duration_s: 2.8284271247461903
    divisor: 1
  - name: stop_x_slow
    role: maneuver
    steps: [1, 0]
    start_velocity: [0.25, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 4.0
    divisor: 1
  - name: stop_x_fast
    role: maneuver
    steps: [2, 0]
    start_velocity: [0.5, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 4.0
    divisor: 1
  - name: stop_diag_slow
    role: maneuver
    steps: [1, 1]
    start_velocity: [0.1767766952966369, 0.1767766952966369]
    end_velocity: [0.0, 0.0]
    duration_s: 5.656854249492381
    divisor: 1
  - name: stop_diag_fast
    role: maneuver
    steps: [1, 1]
    start_velocity: [0.3535533905932738, 0.3535533905932738]
    end_velocity: [0.0, 0.0]
    duration_s: 2.8284271247461903
    divisor: 1
  - name: speed_up_x
    role: maneuver
    steps: [1, 0]
    start_velocity: [0.25, 0.0]
    end_velocity: [0.5, 0.0]
    duration_s: 1.3333333333333333
    divisor: 1
  - name: slow_down_x
    role: maneuver
    steps: [1, 0]
    start_velocity: [0.5, 0.0]
    end_velocity: [0.25, 0.0]
    duration_s: 1.3333333333333333
    divisor: 1
  - name: speed_up_diag
    role: maneuver
    steps: [1, 1]
    start_velocity: [0.1767766952966369, 0.1767766952966369]
    end_velocity: [0.3535533905932738, 0.3535533905932738]
    duration_s: 1.885618083164127
    divisor: 1
  - name: slow_down_diag
    role: maneuver
    steps: [1, 1]
    start_velocity: [0.3535533905932738, 0.3535533905932738]
    end_velocity: [0.1767766952966369, 0.1767766952966369]
    duration_s: 1.885618083164127
    divisor: 1
  - name: turn_left_slow
    role: maneuver
    steps: [1, 1]
    start_velocity: [0.25, 0.0]
    end_velocity: [0.0, 0.25]
    duration_s: 4.0
    divisor: 1
  - name: turn_left_fast
    role: maneuver
    steps: [1, 1]
    start_velocity: [0.5, 0.0]
    end_velocity: [0.0, 0.5]
    duration_s: 2.0
    divisor: 1
  - name: turn_right_slow
    role: maneuver
    steps: [1, 1]
    start_velocity: [0.0, 0.25]
    end_velocity: [0.25, 0.0]
    duration_s: 4.0
    divisor: 1
  - name: turn_right_fast
    role: maneuver
    steps: [1, 1]
    start_velocity: [0.0, 0.5]
    end_velocity: [0.5, 0.0]
    duration_s: 2.0
    divisor: 1
  - name: turn_diag_left_fast
    role: maneuver
    steps: [0, 2]
    start_velocity: [0.3535533905932738, 0.3535533905932738]
    end_velocity: [-0.3535533905932738, 0.3535533905932738]
    duration_s: 2.82842712474619
    divisor: 1
  - name: turn_diag_right_fast
    role: maneuver
    steps: [2, 0]
    start_velocity: [0.3535533905932738, 0.3535533905932738]
    end_velocity: [0.3535533905932738, -0.3535533905932738]
    duration_s: 2.82842712474619
    divisor: 1
  - name: bend_x_to_diag
    role: maneuver
    steps: [2, 1]
    start_velocity: [0.5, 0.0]
    end_velocity: [0.3535533905932738, 0.3535533905932738]
    duration_s: 2.5
    divisor: 1
  - name: bend_diag_to_x
    role: maneuver
    steps: [2, 1]
    start_velocity: [0.3535533905932738, 0.3535533905932738]
    end_velocity: [0.5, 0.0]
    duration_s: 2.5
    divisor: 1
  - name: bend_y_to_diag
    role: maneuver
    steps: [1, 2]
    start_velocity: [0.0, 0.5]
    end_velocity: [0.3535533905932738, 0.3535533905932738]
    duration_s: 2.5
    divisor: 1
  - name: bend_diag_to_y
    role: maneuver
    steps: [1, 2]
    start_velocity: [0.3535533905932738, 0.3535533905932738]
    end_velocity: [0.0, 0.5]
    duration_s: 2.5
    divisor: 1
  - name: uturn_left_slow
    role: maneuver
    steps: [0, 1]
    start_velocity: [0.25, 0.0]
    end_velocity: [-0.25, 0.0]
    duration_s: 4.0
    divisor: 1
  - name: uturn_left_fast
    role: maneuver
    steps: [0, 2]
    start_velocity: [0.5, 0.0]
    end_velocity: [-0.5, 0.0]
    duration_s: 4.5
    divisor: 1
  - name: uturn_right_slow
    role: maneuver
    steps: [0, 1]
    start_velocity: [-0.25, 0.0]
    end_velocity: [0.25, 0.0]
    duration_s: 4.0
    divisor: 1
  - name: uturn_right_fast
    role: maneuver
    steps: [0, 2]
    start_velocity: [-0.5, 0.0]
    end_velocity: [0.5, 0.0]
    duration_s: 4.5
    divisor: 1
  - name: lane_change_left_slow
    role: maneuver
    steps: [2, 1]
    start_velocity: [0.25, 0.0]
    end_velocity: [0.25, 0.0]
    duration_s: 4.0
    divisor: 1
  - name: lane_change_left_fast
    role: maneuver
    steps: [3, 1]
    start_velocity: [0.5, 0.0]
    end_velocity: [0.5, 0.0]
    duration_s: 3.0
    divisor: 1
  - name: lane_change_right_slow
    role: maneuver
    steps: [1, 2]
    start_velocity: [0.0, 0.25]
    end_velocity: [0.0, 0.25]
    duration_s: 4.0
    divisor: 1
  - name: lane_change_right_fast
    role: maneuver
    steps: [1, 3]
    start_velocity: [0.0, 0.5]
    end_velocity: [0.0, 0.5]
    duration_s: 3.0
    divisor: 1
policies:
  tracking:
    position_weight: 10.0
    velocity_weight: 5.0
    lean_weight: 400.0
    start_blend_s: 0.3
    feedforward: inverse
    outer_period_s: 0.01
  domains:
    scale_m: 0.15
    goal_ratio: 0.8
    outer_ratio: 1.3
verification:
  surface_samples: 92
  interior_samples: 20
  seed: 0
  noise:
    position_std: [0.001, 0.001, 0.005, 0.005]
    shape_std: [0.0005, 0.0005, 0.002, 0.002]
  lean_offset_deg: 0.2
  lean_rate_offset_deg_s: 0.5
  initial_lean: tracking
  switch_samples: 48
  switch_ratio: 0.25
  switch_lean_deg: 0.2
  switch_lean_rate_deg_s: 0.75
  plant_friction: false
  jit: true
  min_scale_m: 0.02
  max_scale_m: 0.15
  bracket_factor: 2.0
  bisection_steps: 4
  screening_samples: 32
  quarter_turn: true
  size_domains: true
  ladder: true
  ladder_max_scale_m: 1.0
  ladder_min_scale_m: 0.05
  workers: 2
instantiate:
  grid_spacing_m: null
  coverage_target: 1.0
  max_iterations: 3
  coverage_samples: 20000
  seed: 0
  velocity_box_m_s: [0.1, 0.1]
  collision_domain: outer
  footprint_radius_m: null
  unknown_specks_max_m2: 0.01
  scales: ladder
  refine_within_m: null
  margin_within_m: 0.2
  refined_instance_budget: 2000000
  workers: 1
  tile_m: 20.0
graph:
  relation: gracefully_prepares
  tolerance:
    position: 1.0e-06
    velocity: 1.0e-06
    acceleration: 1.0e-06
    shape_angle: 1.0e-06
    shape_rate: 1.0e-06
    gain: 1.0e-09
    containment: 1.0e-09
  form: explicit
plan:
  criterion: time
  goal: null
  footprint_radius_m: null
  goal_tolerance_m: 0.25
  approach_leg_m: 0.75
  reach:
    samples: 3000
    seed: 0
    moving_speed_m_s: 0.1
supervisor:
  resume_from_balancing: true
  goal_wait_s: 2.0
  schedule_window_s: 0.05
  switch_gate: region
  approach:
    enabled: true
    speed_m_s: 0.1
    max_distance_m: 6.0
    settle_s: 3.0
    final_acceleration_m_s2: 0.01
    candidates: 64
    max_start_speed_m_s: 0.05
    max_start_lean_deg: 1.0
execution:
  timeout_s: 120.0
  balancing_timeout_s: 10.0
sim:
  outer_period_s: 0.01
  real_time: false
  watchdog_s: 0.1
  plant:
    initial_state: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    friction: true
    lean_limit_deg: 8.0
    noise:
      position_std: [0.0, 0.0, 0.0, 0.0]
      shape_std: [0.0, 0.0, 0.0, 0.0]
    seed: 0
    forces: []
    jit: false
  detection_range_m: null
serial:
  port: ''
  baud_rate: 230400
  tick_period_s: 0.01
  heartbeat_period_s: 0.02
  connect_timeout_s: 2.0
  obstacle_timeout_s: 0.5
mujoco:
  timestep_s: 0.001
  friction: 1.0
  torsional_friction_m: 0.01
  rolling_friction_m: 0.0001
  condim: 4
  contact_timeconst_s: 0.004
  contact_impedance: 0.99
  cone: elliptic
  integrator: implicitfast
  drive_friction: model
  yaw_stiffness_nm_rad: 200.0
  yaw_damping_nms_rad: 20.0
  start_heading_deg: 0.0
demo:
  map: lab.yaml
  surveillance_map: lab_loop.yaml
  goal: [2.0, 2.0]
  starts:
  - x: 0.5
    y: 0.5
  - x: 3.0
    y: 0.5
  - x: 0.5
    y: 3.0
  - x: 3.0
    y: 3.0
  drag_start:
    x: 3.0
    y: 3.0
  drag:
    kind: drag
    start_s: 1.5
    duration_s: 0.8
    force_xy: [0.0, 40.0]
    ramp_s: 0.1
  surveillance_start:
    x: 0.5
    y: 0.5
  surveillance:
    goals:
    - position: [2.0, 0.5]
      velocity: [0.5, 0.0]
    - position: [3.0, 2.0]
      velocity: [0.0, 0.5]
    - position: [1.5, 3.0]
      velocity: [-0.5, 0.0]
    - position: [0.5, 1.5]
      velocity: [0.0, -0.5]
    loops: 5
  animation: true
emulator:
  time_scale: 1.0
  report_period_s: 0.005
  max_lag_s: 0.05
  history_limit: 20000
  obstacle_report_period_s: 0.05
  detection_range_m: null
  plant:
    initial_state: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    friction: true
    lean_limit_deg: 8.0
    noise:
      position_std: [0.0, 0.0, 0.0, 0.0]
      shape_std: [0.0, 0.0, 0.0, 0.0]
    seed: 0
    forces: []
    jit: false
  faults:
    bit_flip_probability: 0.0
    drop_probability: 0.0
    duplicate_probability: 0.0
    direction: both
    blackouts: []
    vanish_after_s: null
    seed: null
