"""A development tool: the robot's firmware emulated behind a pseudo-terminal, with link faults."""
