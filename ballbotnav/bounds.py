"""Upper bounds of every size, count, rate, duration and worker setting.

Far beyond any real use, low enough that no setting can make a stage allocate
without limit or run for ever (docs/configuration.md). Constants only, so the
command line can name them in its options without importing the configuration
machinery.
"""

from __future__ import annotations

MAX_WORKERS = 256
"""Most worker processes of a stage."""
MAX_SAMPLES = 100_000
"""Most verification samples of one kind per policy."""
MAX_BISECTION_STEPS = 60
"""Most bisection steps of the domain sizing (2^-60: below float resolution)."""
MAX_COVERAGE_SAMPLES = 10_000_000
"""Most samples of a coverage estimate."""
MAX_LIST_ITEMS = 1_000
"""Most entries of a list setting (primitives of a palette, goals of a task, starts)."""
MAX_LOOPS = 10_000
"""Most loops of a surveillance task."""
MAX_HISTORY = 10_000_000
"""Most records a history keeps."""
MAX_BAUD_RATE = 10_000_000
"""Fastest serial line (baud)."""
MAX_RATE_HZ = 100_000.0
"""Highest loop rate or mesh density (1/s)."""
MAX_DURATION_S = 86_400.0
"""Longest duration or timeout (s): one day."""
MAX_MESH_INTERVALS = 10_000
"""Most collocation mesh intervals (or their rounding multiple)."""
MAX_SAMPLES_PER_INTERVAL = 1_000
"""Most stored samples per mesh interval."""
MAX_SOLVER_ITERATIONS = 100_000
"""Most iterations of the NLP solver."""
MAX_DISTANCE_PARAMETER_M = 100.0
"""Largest grid spacing d of a palette (m)."""
BRIDGE_DIVISORS = (1, 2, 4, 8, 16)
"""Allowed grid divisors of a primitive: its steps are of d / divisor (> 1: a bridging move between refined grids)."""
