"""Executing a plan: the driver interface, the hybrid supervisor, runs and surveillance."""
