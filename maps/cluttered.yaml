# ballbotnav cluttered room: 6 m x 6 m, 6 boxes and 6 round obstacles
# (seed 6), at least 0.9 m apart and 0.5 m from the walls;
# (0.5, 0.5), (3, 3) and (5.5, 5.5) m kept clear by 0.8 m.
image: cluttered.pgm
mode: trinary
resolution: 0.05
origin: [-0.5, -0.5, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
