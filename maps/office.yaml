# ballbotnav office map: two rooms (x in [0, 3.2] and [3.3, 6.5] m, y in [0, 4] m)
# joined by a doorway at x = 3.2..3.3 m, y = 1.4..2.6 m (1.2 m wide).
image: office.pgm
mode: trinary
resolution: 0.05
origin: [-0.5, -0.5, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
