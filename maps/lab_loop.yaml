# ballbotnav lab map for surveillance: 3.5 m x 3.5 m free area, one 0.6 m box at (1.75, 1.75).
# Loop goals e.g. at (1.0, 1.0), (2.5, 1.0), (2.5, 2.5), (1.0, 2.5) m.
image: lab_loop.pgm
mode: trinary
resolution: 0.05
origin: [-0.5, -0.5, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
