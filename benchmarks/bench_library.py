"""Benchmark script: `python -m benchmarks.bench_library [--json]` (see ballbotnav/bench/library.py)."""

from ballbotnav.bench.library import main

if __name__ == "__main__":
    main()
