# The fast palette (issue #17): cruises at 1.0 and (diagonally) 1.5 m/s, near-minimum-time moves
# (ballbotnav.primitives.fast_palette). Opt-in: pass it with `-c configs/fast.yaml` to
# design-primitives and every later stage (or `bench --suite arrival --palette fast`).
# Every other key takes its value from configs/default.yaml. The lab demo's surveillance
# goals move at 0.5 m/s, a speed this palette has no trim for: run `demo` on the default palette.
# Regenerate with: python -m ballbotnav.stages.settings --fast > configs/fast.yaml
model:
  trim_speed_limit_m_s: 1.5
primitives:
  distance_parameter_m: 0.5
  lean_bound_deg: 4.3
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
  - name: cruise_x_fast
    role: trim
    steps: [1, 0]
    start_velocity: [1.0, 0.0]
    end_velocity: [1.0, 0.0]
    duration_s: null
    divisor: 1
  - name: cruise_diag_fast
    role: trim
    steps: [1, 1]
    start_velocity: [0.7071067811865476, 0.7071067811865476]
    end_velocity: [0.7071067811865476, 0.7071067811865476]
    duration_s: null
    divisor: 1
  - name: cruise_diag_rapid
    role: trim
    steps: [1, 1]
    start_velocity: [1.0606601717798214, 1.0606601717798214]
    end_velocity: [1.0606601717798214, 1.0606601717798214]
    duration_s: null
    divisor: 1
  - name: move_x1
    role: maneuver
    steps: [1, 0]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 2.4
    divisor: 1
  - name: move_x2
    role: maneuver
    steps: [2, 0]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 3.1
    divisor: 1
  - name: move_x3
    role: maneuver
    steps: [3, 0]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 3.6
    divisor: 1
  - name: move_x4
    role: maneuver
    steps: [4, 0]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 4.1
    divisor: 1
  - name: move_diag1
    role: maneuver
    steps: [1, 1]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 2.8
    divisor: 1
  - name: move_diag2
    role: maneuver
    steps: [2, 2]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 3.6
    divisor: 1
  - name: move_diag3
    role: maneuver
    steps: [3, 3]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 4.3
    divisor: 1
  - name: move_knight_x
    role: maneuver
    steps: [2, 1]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 3.3
    divisor: 1
  - name: move_knight_y
    role: maneuver
    steps: [1, 2]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 3.3
    divisor: 1
  - name: move_long_knight_x
    role: maneuver
    steps: [3, 1]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 3.8
    divisor: 1
  - name: move_long_knight_y
    role: maneuver
    steps: [1, 3]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 3.8
    divisor: 1
  - name: move_x3_y2
    role: maneuver
    steps: [3, 2]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 3.9
    divisor: 1
  - name: move_x2_y3
    role: maneuver
    steps: [2, 3]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 3.9
    divisor: 1
  - name: move_x4_y1
    role: maneuver
    steps: [4, 1]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 4.3
    divisor: 1
  - name: move_x1_y4
    role: maneuver
    steps: [1, 4]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 4.3
    divisor: 1
  - name: move_x4_y2
    role: maneuver
    steps: [4, 2]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 4.4
    divisor: 1
  - name: move_x2_y4
    role: maneuver
    steps: [2, 4]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 4.4
    divisor: 1
  - name: move_x4_y3
    role: maneuver
    steps: [4, 3]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 4.6
    divisor: 1
  - name: move_x3_y4
    role: maneuver
    steps: [3, 4]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 4.6
    divisor: 1
  - name: move_diag4
    role: maneuver
    steps: [4, 4]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 4.9
    divisor: 1
  - name: move_x6
    role: maneuver
    steps: [6, 0]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 5.05
    divisor: 1
  - name: move_x8
    role: maneuver
    steps: [8, 0]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 5.9
    divisor: 1
  - name: move_diag6
    role: maneuver
    steps: [6, 6]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 6.0
    divisor: 1
  - name: move_diag8
    role: maneuver
    steps: [8, 8]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 6.9
    divisor: 1
  - name: move_x5
    role: maneuver
    steps: [5, 0]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 4.48
    divisor: 1
  - name: move_x5_y1
    role: maneuver
    steps: [5, 1]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 4.58
    divisor: 1
  - name: move_x1_y5
    role: maneuver
    steps: [1, 5]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 4.58
    divisor: 1
  - name: move_x5_y2
    role: maneuver
    steps: [5, 2]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 4.68
    divisor: 1
  - name: move_x2_y5
    role: maneuver
    steps: [2, 5]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 4.68
    divisor: 1
  - name: move_x5_y3
    role: maneuver
    steps: [5, 3]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 4.89
    divisor: 1
  - name: move_x3_y5
    role: maneuver
    steps: [3, 5]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 4.89
    divisor: 1
  - name: move_x5_y4
    role: maneuver
    steps: [5, 4]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 5.1
    divisor: 1
  - name: move_x4_y5
    role: maneuver
    steps: [4, 5]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 5.1
    divisor: 1
  - name: move_diag5
    role: maneuver
    steps: [5, 5]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 5.41
    divisor: 1
  - name: move_x6_y1
    role: maneuver
    steps: [6, 1]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 4.99
    divisor: 1
  - name: move_x1_y6
    role: maneuver
    steps: [1, 6]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 4.99
    divisor: 1
  - name: move_x6_y2
    role: maneuver
    steps: [6, 2]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 5.1
    divisor: 1
  - name: move_x2_y6
    role: maneuver
    steps: [2, 6]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 5.1
    divisor: 1
  - name: move_x6_y3
    role: maneuver
    steps: [6, 3]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 5.3
    divisor: 1
  - name: move_x3_y6
    role: maneuver
    steps: [3, 6]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 5.3
    divisor: 1
  - name: move_x6_y4
    role: maneuver
    steps: [6, 4]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 5.51
    divisor: 1
  - name: move_x4_y6
    role: maneuver
    steps: [4, 6]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 5.51
    divisor: 1
  - name: move_x6_y5
    role: maneuver
    steps: [6, 5]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 5.71
    divisor: 1
  - name: move_x5_y6
    role: maneuver
    steps: [5, 6]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 5.71
    divisor: 1
  - name: move_x7
    role: maneuver
    steps: [7, 0]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 5.41
    divisor: 1
  - name: move_x7_y1
    role: maneuver
    steps: [7, 1]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 5.41
    divisor: 1
  - name: move_x1_y7
    role: maneuver
    steps: [1, 7]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 5.41
    divisor: 1
  - name: move_x7_y2
    role: maneuver
    steps: [7, 2]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 5.51
    divisor: 1
  - name: move_x2_y7
    role: maneuver
    steps: [2, 7]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 5.51
    divisor: 1
  - name: move_x7_y3
    role: maneuver
    steps: [7, 3]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 5.61
    divisor: 1
  - name: move_x3_y7
    role: maneuver
    steps: [3, 7]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 5.61
    divisor: 1
  - name: move_x7_y4
    role: maneuver
    steps: [7, 4]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 5.82
    divisor: 1
  - name: move_x4_y7
    role: maneuver
    steps: [4, 7]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 5.82
    divisor: 1
  - name: move_x7_y5
    role: maneuver
    steps: [7, 5]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 6.02
    divisor: 1
  - name: move_x5_y7
    role: maneuver
    steps: [5, 7]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 6.02
    divisor: 1
  - name: move_x7_y6
    role: maneuver
    steps: [7, 6]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 6.23
    divisor: 1
  - name: move_x6_y7
    role: maneuver
    steps: [6, 7]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 6.23
    divisor: 1
  - name: move_diag7
    role: maneuver
    steps: [7, 7]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 6.44
    divisor: 1
  - name: move_x8_y1
    role: maneuver
    steps: [8, 1]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 5.82
    divisor: 1
  - name: move_x1_y8
    role: maneuver
    steps: [1, 8]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 5.82
    divisor: 1
  - name: move_x8_y2
    role: maneuver
    steps: [8, 2]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 5.92
    divisor: 1
  - name: move_x2_y8
    role: maneuver
    steps: [2, 8]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 5.92
    divisor: 1
  - name: move_x8_y3
    role: maneuver
    steps: [8, 3]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 6.02
    divisor: 1
  - name: move_x3_y8
    role: maneuver
    steps: [3, 8]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 6.02
    divisor: 1
  - name: move_x8_y4
    role: maneuver
    steps: [8, 4]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 6.13
    divisor: 1
  - name: move_x4_y8
    role: maneuver
    steps: [4, 8]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 6.13
    divisor: 1
  - name: move_x8_y5
    role: maneuver
    steps: [8, 5]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 6.23
    divisor: 1
  - name: move_x5_y8
    role: maneuver
    steps: [5, 8]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 6.23
    divisor: 1
  - name: move_x8_y6
    role: maneuver
    steps: [8, 6]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 6.44
    divisor: 1
  - name: move_x6_y8
    role: maneuver
    steps: [6, 8]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 6.44
    divisor: 1
  - name: move_x8_y7
    role: maneuver
    steps: [8, 7]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 6.64
    divisor: 1
  - name: move_x7_y8
    role: maneuver
    steps: [7, 8]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 6.64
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
  - name: start_x_fast
    role: maneuver
    steps: [3, 0]
    start_velocity: [0.0, 0.0]
    end_velocity: [1.0, 0.0]
    duration_s: 2.7
    divisor: 1
  - name: stop_x_fast
    role: maneuver
    steps: [3, 0]
    start_velocity: [1.0, 0.0]
    end_velocity: [0.0, 0.0]
    duration_s: 2.7
    divisor: 1
  - name: start_diag_fast
    role: maneuver
    steps: [2, 2]
    start_velocity: [0.0, 0.0]
    end_velocity: [0.7071067811865476, 0.7071067811865476]
    duration_s: 2.8
    divisor: 1
  - name: stop_diag_fast
    role: maneuver
    steps: [2, 2]
    start_velocity: [0.7071067811865476, 0.7071067811865476]
    end_velocity: [0.0, 0.0]
    duration_s: 2.8
    divisor: 1
  - name: start_diag_rapid
    role: maneuver
    steps: [4, 4]
    start_velocity: [0.0, 0.0]
    end_velocity: [1.0606601717798214, 1.0606601717798214]
    duration_s: 3.6
    divisor: 1
  - name: stop_diag_rapid
    role: maneuver
    steps: [4, 4]
    start_velocity: [1.0606601717798214, 1.0606601717798214]
    end_velocity: [0.0, 0.0]
    duration_s: 3.6
    divisor: 1
  - name: speed_up_diag
    role: maneuver
    steps: [3, 3]
    start_velocity: [0.7071067811865476, 0.7071067811865476]
    end_velocity: [1.0606601717798214, 1.0606601717798214]
    duration_s: 1.7
    divisor: 1
  - name: slow_down_diag
    role: maneuver
    steps: [3, 3]
    start_velocity: [1.0606601717798214, 1.0606601717798214]
    end_velocity: [0.7071067811865476, 0.7071067811865476]
    duration_s: 1.7
    divisor: 1
  - name: bend_x_to_diag
    role: maneuver
    steps: [4, 2]
    start_velocity: [1.0, 0.0]
    end_velocity: [0.7071067811865476, 0.7071067811865476]
    duration_s: 2.4
    divisor: 1
  - name: bend_diag_to_x
    role: maneuver
    steps: [4, 2]
    start_velocity: [0.7071067811865476, 0.7071067811865476]
    end_velocity: [1.0, 0.0]
    duration_s: 2.4
    divisor: 1
  - name: bend_y_to_diag
    role: maneuver
    steps: [2, 4]
    start_velocity: [0.0, 1.0]
    end_velocity: [0.7071067811865476, 0.7071067811865476]
    duration_s: 2.4
    divisor: 1
  - name: bend_diag_to_y
    role: maneuver
    steps: [2, 4]
    start_velocity: [0.7071067811865476, 0.7071067811865476]
    end_velocity: [0.0, 1.0]
    duration_s: 2.4
    divisor: 1
