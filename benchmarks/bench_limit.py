"""Benchmark script: `python -m benchmarks.bench_limit [--json]` (see ballbotnav/bench/limit.py)."""

from ballbotnav.bench.limit import main

if __name__ == "__main__":
    main()
