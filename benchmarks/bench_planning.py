"""Benchmark script: `python -m benchmarks.bench_planning [--json]` (see ballbotnav/bench/planning.py)."""

from ballbotnav.bench.planning import main

if __name__ == "__main__":
    main()
