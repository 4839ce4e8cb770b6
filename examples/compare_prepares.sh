#!/usr/bin/env bash
# Graceful composition against the plain prepares relation, on the bundled lab map.
# Runs the pipeline twice -- with the default config and with configs/prepares-comparison.yaml --
# and prints the largest lean-reference step at a handover of point-point runs from four starts.
# Usage: bash examples/compare_prepares.sh [OUT_DIR]
set -euo pipefail
out=${1:-compare-out}
here=$(cd "$(dirname "$0")/.." && pwd)

pipeline() {  # name, config file or ""
  local dir="$out/$1" config=()
  [ -n "$2" ] && config=(--config "$2")
  mkdir -p "$dir"
  ballbotnav design-primitives "${config[@]}" -o "$dir/primitives.h5" --no-progress > /dev/null
  ballbotnav synthesize-policies "$dir/primitives.h5" "${config[@]}" -o "$dir/policies.h5" --no-progress > /dev/null
  ballbotnav verify "$dir/policies.h5" "${config[@]}" -o "$dir/verified.h5" --no-progress > /dev/null
  ballbotnav instantiate "$dir/verified.h5" --map "$here/maps/lab.yaml" "${config[@]}" -o "$dir/library.h5" --no-progress > /dev/null
  ballbotnav graph "$dir/library.h5" "${config[@]}" -o "$dir/graph.h5" > /dev/null
  ballbotnav plan "$dir/graph.h5" --goal 2,2 -o "$dir/tree.h5" > /dev/null
  for start in 0.5,0.5 3,0.5 0.5,3 3,3; do
    ballbotnav simulate "$dir/tree.h5" --start "$start" -o "$dir/run_$start.h5" --json |
      python -c "import json, sys; r = json.load(sys.stdin); print(f\"$1  start $start: {r['outcome']}, largest handover step {r['max_handover_jump_deg']:.3f} deg\")"
  done
}

pipeline graceful ""
pipeline prepares "$here/configs/prepares-comparison.yaml"
