"""Benchmark script: `python -m benchmarks.bench_verify [--json]` (see ballbotnav/bench/verify.py)."""

from ballbotnav.bench.verify import main

if __name__ == "__main__":
    main()
