#!/usr/bin/env bash
# The pipeline stage by stage on the bundled lab map, as `ballbotnav demo` runs it.
# Usage: bash examples/pipeline.sh [OUT_DIR]
set -euo pipefail
out=${1:-pipeline-out}
here=$(cd "$(dirname "$0")/.." && pwd)
mkdir -p "$out"
cd "$out"

ballbotnav design-primitives -o primitives.h5                # the palette M(d): 42 primitives
ballbotnav synthesize-policies primitives.h5 -o policies.h5   # TV-LQR tracking laws and domains
ballbotnav verify policies.h5 -o verified.h5                  # simulate, size the domains
ballbotnav instantiate verified.h5 --map "$here/maps/lab.yaml" -o library.h5
ballbotnav graph library.h5 -o graph.h5 --graphml graph.graphml
ballbotnav plan graph.h5 --goal 2,2 -o tree.h5                # one tree serves every start
ballbotnav simulate tree.h5 --start 0.5,0.5 -o run.h5
ballbotnav simulate tree.h5 --start 3,3 --drag 4:0,40:0.8 -o drag.h5

ballbotnav check primitives.h5 verified.h5 library.h5 graph.h5 tree.h5 run.h5 drag.h5
ballbotnav plot tree.h5 -o tree.png
ballbotnav plot drag.h5 -o drag.png
ballbotnav plot drag.h5 --kind angles -o drag_angles.png
ballbotnav inspect run.h5

ballbotnav export drag.h5 -o drag.csv                         # one row per tick, for PlotJuggler or a spreadsheet
if python -c "import mcap_ros2" 2>/dev/null; then             # the 'mcap' extra: pip install 'ballbotnav[mcap]'
    ballbotnav export drag.h5 -o drag.mcap                    # open in Foxglove, or: ros2 bag play drag.mcap
    ballbotnav export tree.h5 -o tree.mcap                    # the map, the start domains, the tree's routes
fi
