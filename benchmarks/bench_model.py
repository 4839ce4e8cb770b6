"""Benchmark script: `python -m benchmarks.bench_model [--json]` (see ballbotnav/bench/model.py)."""

from ballbotnav.bench.model import main

if __name__ == "__main__":
    main()
