# The bundled lab scenario (the paper's experiments): `ballbotnav demo --config configs/lab.yaml`.
# Every other key takes its value from configs/default.yaml.
demo:
  map: lab.yaml                 # 3.5 m x 3.5 m free area with three boxes (maps/README.md)
  surveillance_map: lab_loop.yaml
  goal: [2.0, 2.0]              # point-point goal, at rest
  starts:
    - {x: 0.5, y: 0.5}
    - {x: 3.0, y: 0.5}
    - {x: 0.5, y: 3.0}
    - {x: 3.0, y: 3.0}
  drag_start: {x: 3.0, y: 3.0}
  drag: {kind: drag, start_s: 1.5, duration_s: 0.8, force_xy: [0.0, 40.0], ramp_s: 0.1}
  surveillance_start: {x: 0.5, y: 0.5}
  surveillance:
    loops: 5
    goals:
      - {position: [2.0, 0.5], velocity: [0.5, 0.0]}
      - {position: [3.0, 2.0], velocity: [0.0, 0.5]}
      - {position: [1.5, 3.0], velocity: [-0.5, 0.0]}
      - {position: [0.5, 1.5], velocity: [0.0, -0.5]}
