# ballbotnav lab map: 3.5 m x 3.5 m free area, x, y in [0, 3.5] m, three boxes.
# Point-point goal (2, 2) m; starts (0.5, 0.5), (3.0, 0.5), (0.5, 3.0), (3.0, 3.0) m.
image: lab.pgm
mode: trinary
resolution: 0.05
origin: [-0.5, -0.5, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
