"""The generated warehouse map (moved to :mod:`ballbotnav.bench.warehouse`); ``python -m benchmarks.warehouse``."""

from ballbotnav.bench.warehouse import *  # noqa: F403
from ballbotnav.bench.warehouse import main

if __name__ == "__main__":
    main()
