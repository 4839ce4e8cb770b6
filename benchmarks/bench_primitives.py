"""Benchmark script: `python -m benchmarks.bench_primitives [--json]` (see ballbotnav/bench/primitives.py)."""

from ballbotnav.bench.primitives import main

if __name__ == "__main__":
    main()
