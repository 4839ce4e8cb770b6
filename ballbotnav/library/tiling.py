"""Instantiation in map tiles on worker processes or a Dask cluster.

Whether a template is clear at a grid point depends only on the map cells
its swept footprint covers, a bounded neighbourhood of the point's anchor
cell. ``instantiate`` can therefore test the points of one grid in square
tiles of the map, each on a worker, and assemble the pairs as if it had
tested them at once: a tile's worker reads only its window of the padded
map grid (the tile's anchors plus the padding every footprint stays within),
so it sees every cell a test reads and no more.

What stays central, in the calling process, is everything that depends on
all the points of a grid: which points are tested, the instance budget of
the refinement grids, the coverage estimate, and the final sort. The
workers receive the palette's rasterisation state and the padded map once
(an initializer of a process pool, or one broadcast ``scatter`` to a Dask
cluster), then one small job per tile: its window and its points. Results
are collected in tile order, and the assembled library is the same, array
for array, as one made in a single process (tested), whatever the tile size
or number of workers.

The tree is not computed in tiles: a single-goal Dijkstra settles nodes in
the global order of their cost-to-go, so a tile cannot finish before the
tiles between it and the goal have; see ``docs/navigation.md``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
from collections.abc import Iterator
from typing import Any, Protocol

import numpy as np

from ballbotnav.library.templates import IntArray

_WORKER_STATE: dict[str, Any] = {}
"""In a local worker process: the :class:`_Shared` state the initializer installed."""


@dataclasses.dataclass(frozen=True)
class RungJob:
    """The parameters of one grid's point tests (see ``_Rungs.test`` in :mod:`~ballbotnav.library.instantiation`)."""

    spacing: float
    free_scale_m: float = math.inf
    budget: float = math.inf
    template_ids: IntArray | None = None


@dataclasses.dataclass(frozen=True)
class TileJob:
    """One tile of a grid: the window of the padded map grid its worker reads, and its points."""

    bounds: tuple[int, int, int, int]
    """``(row0, row1, col0, col1)`` of the window in the padded map grid."""
    points: IntArray
    """(n, 2) grid indices of the tile's points."""
    job: RungJob


class _TestGrid(Protocol):
    """What tiling needs of the padded map grid of ``instantiate``."""

    blocked: np.ndarray
    pad: int

    def anchors(self, index: IntArray, spacing: float) -> tuple[IntArray, Any]: ...  # pragma: no cover - protocol

    def window(self, bounds: tuple[int, int, int, int]) -> Any: ...  # pragma: no cover - protocol


class _Tester(Protocol):
    """What tiling needs of the template tests of ``instantiate``: parts per rung, each with ``compact()``."""

    def rung_parts(self, grid: Any, points: IntArray, job: RungJob) -> list[Any]: ...  # noqa: D102


def split_tiles(grid: _TestGrid, points: IntArray, job: RungJob, tile_cells: int) -> list[TileJob]:
    """The non-empty tiles of ``tile_cells`` × ``tile_cells`` anchor cells holding ``points``, row-major.

    Each tile's window spans its points' anchor cells and ``grid.pad``
    cells around them (clipped to the padded grid, which already carries
    that padding around the map).
    """
    if points.shape[0] == 0:
        return []
    anchors, _ = grid.anchors(points, job.spacing)
    tile = anchors // tile_cells
    columns = int(tile[:, 1].max()) + 1
    key = tile[:, 0] * columns + tile[:, 1]
    order = np.argsort(key, kind="stable")
    keys, first = np.unique(key[order], return_index=True)
    rows, cols = grid.blocked.shape
    jobs = []
    for members in np.split(order, first[1:]):
        a = anchors[members]
        row0, col0 = a.min(axis=0) - grid.pad
        row1, col1 = a.max(axis=0) + grid.pad + 1
        bounds = (max(int(row0), 0), min(int(row1), rows), max(int(col0), 0), min(int(col1), cols))
        jobs.append(TileJob(bounds=bounds, points=points[members], job=job))
    return jobs


@dataclasses.dataclass(frozen=True)
class _Shared:
    """What every worker gets once: the template tests and the padded map grid (one object, one Dask future)."""

    rungs: _Tester
    grid: _TestGrid


def run_tile(shared: _Shared | None, tile: TileJob) -> list[Any]:
    """A worker's task: the rung parts of one tile (``shared`` None: the state its initializer installed)."""
    state = shared if shared is not None else _WORKER_STATE["shared"]
    parts = state.rungs.rung_parts(state.grid.window(tile.bounds), tile.points, tile.job)
    return [part.compact() for part in parts]  # half the bytes to send back


def _install(shared: _Shared) -> None:
    """Initializer of a local worker: keep the shared state for :func:`run_tile`."""
    _WORKER_STATE["shared"] = shared


@dataclasses.dataclass
class TileRunner:
    """Runs the point tests of each grid in tiles on an executor, results in tile order.

    Made by :func:`tile_runner`; ``rung_parts`` is what ``_Rungs.test`` calls.
    """

    submit: Any
    """``submit(fn, *args)`` of the executor, returning a future."""
    shared: Any
    """What :func:`run_tile` gets as ``shared``: None (installed in the workers) or a Dask future of it."""
    tile_cells: int
    tiles: int = 0
    """Tiles run so far."""

    def rung_parts(self, grid: _TestGrid, points: IntArray, job: RungJob) -> list[list[Any]]:
        """The rung parts of every tile of ``points`` (see ``_Rungs.rung_parts``)."""
        jobs = split_tiles(grid, points, job, self.tile_cells)
        futures = [self.submit(run_tile, self.shared, tile) for tile in jobs]
        try:
            parts = [future.result() for future in futures]
        except BaseException:
            for future in futures:
                future.cancel()
            raise
        self.tiles += len(jobs)
        return parts


@contextlib.contextmanager
def tile_runner(
    rungs: _Tester, grid: _TestGrid, tile_cells: int, *, workers: int = 1, client: Any = None
) -> Iterator[TileRunner | None]:
    """Where the tiles of one ``instantiate`` run: a Dask ``client``, else ``workers`` local processes.

    Yields None (test in this process, untiled) for one worker and no client.

    Parameters
    ----------
    rungs, grid
        The template tests and the padded map grid, sent to every worker once.
    tile_cells
        Tile side in map cells (anchor cells), at least 1.
    workers
        Local worker processes (``spawn``; ignored with a client).
    client
        A ``distributed.Client``: the state is broadcast with ``client.scatter``
        and the tiles submitted with ``client.submit``.
    """
    if tile_cells < 1:
        raise ValueError(f"tile side must be at least one cell, got {tile_cells}")
    shared = _Shared(rungs, grid)
    if client is not None:
        future = client.scatter(shared, broadcast=True, hash=False)
        try:
            yield TileRunner(submit=lambda fn, *args: client.submit(fn, *args, pure=False), shared=future,
                             tile_cells=tile_cells)
        finally:
            future.release()
        return
    if workers <= 1:
        yield None
        return
    from ballbotnav.workers import process_pool

    with process_pool(workers, _install, (shared,)) as pool:
        yield TileRunner(submit=pool.submit, shared=None, tile_cells=tile_cells)
