# A reduced demo for CI: the full palette, but few verification samples, no scale ladder and no animation.
verification:
  surface_samples: 12
  interior_samples: 4
  switch_samples: 8
  screening_samples: 8
  quarter_turn: false
  bisection_steps: 1
  ladder_max_scale_m: 0.3  # a short ladder: the multi-scale path, in seconds
demo:
  surveillance:
    loops: 2
    goals:
      - {position: [2.0, 0.5], velocity: [0.5, 0.0]}
      - {position: [3.0, 2.0], velocity: [0.0, 0.5]}
      - {position: [1.5, 3.0], velocity: [-0.5, 0.0]}
      - {position: [0.5, 1.5], velocity: [0.0, -0.5]}
  animation: false
