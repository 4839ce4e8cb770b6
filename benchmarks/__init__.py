"""Benchmark scripts and generators (run with ``python -m benchmarks.<name>``)."""
