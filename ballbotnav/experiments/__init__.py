"""Experiments above the stages: the demo, push and drag campaigns, sim-to-sim comparisons."""
