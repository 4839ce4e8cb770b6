"""Multi-scale palettes: every policy of a verified palette at every rung of its scale ladder.

``verify`` records a *ladder* of trim-domain scales at which the whole palette
verified, each rung at most ``1 / goal_ratio`` larger than the next smaller
one. A :class:`ScaledPalette` is the palette at each of those rungs, as one
:class:`~ballbotnav.policies.policy.PolicySet` that ``instantiate`` tiles like
any other: open space then gets large, push-tolerant domains and narrow
passages keep the small ones.

Why every rung and not only the largest that fits: every trim domain has the
same shape up to its scale, so the goal domain of a policy at scale ``s`` (the
end trim's domain shrunk by ``goal_ratio``) lies in the start domain of a
policy at scale ``s'`` with the same junction exactly when
``s' >= goal_ratio * s``. A chain can therefore climb any number of rungs but
only step down one rung per policy; a robot leaving open space for a corridor
needs the intermediate rungs on its way.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from ballbotnav.library.templates import IntArray, PaletteTemplates
from ballbotnav.policies.policy import PolicySet, scaled_policies
from ballbotnav.types import FloatArray

SCALE_RTOL = 1e-6
"""Relative tolerance under which a stored scale is a rung of the palette."""

DISTINCT_RUNG_RTOL = 0.01
"""Rungs closer than this (relative) to a larger kept rung are dropped as duplicates."""


def scaled_name(name: str, scale_m: float) -> str:
    """The name of policy ``name`` at trim-domain scale ``scale_m``: ``"move_x1@0.3m"`` (4 significant digits)."""
    return f"{name}@{scale_m:.4g}m"


def distinct_rungs(scales_m: Sequence[float]) -> tuple[float, ...]:
    """``scales_m`` largest first, without rungs within :data:`DISTINCT_RUNG_RTOL` of a larger one.

    Raises
    ------
    ValueError
        If there is no scale or one is not finite and positive.
    """
    values = sorted((float(s) for s in scales_m), reverse=True)
    if not values or not all(np.isfinite(s) and s > 0.0 for s in values):
        raise ValueError(f"scales must be finite and > 0, got {list(scales_m)}")
    kept = [values[0]]
    for scale in values[1:]:
        if scale < kept[-1] * (1.0 - DISTINCT_RUNG_RTOL):
            kept.append(scale)
    return tuple(kept)


@dataclasses.dataclass(frozen=True, eq=False)
class ScaledPalette:
    """A verified palette at several trim-domain scales, as one policy set.

    Policy ``r P + p`` of :attr:`policies` is base policy ``p`` with its
    domains resized (:meth:`PolicySet.rescaled`) to rung ``scales_m[r]`` and
    named :func:`scaled_name`. Every block of ``P`` keeps the base palette's
    order (trims first).

    Attributes
    ----------
    base : PolicySet
        The palette as verified (at its ``domain_scale_m``).
    scales_m : tuple[float, ...]
        The rungs, largest first (m), distinct (:func:`distinct_rungs`).
    policies : PolicySet
        The ``R P`` policies; its ``domain_scale_m`` and switch region are the base's.
    """

    base: PolicySet
    scales_m: tuple[float, ...]
    policies: PolicySet

    @classmethod
    def build(cls, base: PolicySet, scales_m: Sequence[float]) -> ScaledPalette:
        """The palette ``base`` at every scale of ``scales_m`` (sorted, duplicates dropped)."""
        rungs = distinct_rungs(scales_m)
        blocks = scaled_policies(
            base.policies,
            [rung / base.domain_scale_m for rung in rungs],
            [[scaled_name(p.name, rung) for p in base] for rung in rungs],
        )
        policies = tuple(policy for block in blocks for policy in block)
        return cls(base=base, scales_m=rungs, policies=dataclasses.replace(base, policies=policies))

    def templates(self) -> PaletteTemplates:
        """The templates of :attr:`policies`, from the base palette's (:meth:`PaletteTemplates.at_scales`)."""
        factors = [rung / self.base.domain_scale_m for rung in self.scales_m]
        return PaletteTemplates.from_policies(self.base).at_scales(factors, self.policies.names)

    @property
    def rungs(self) -> int:
        """Number of scales R."""
        return len(self.scales_m)

    def scale_of(self, index: IntArray) -> FloatArray:
        """Trim-domain scale (m) of the policies ``index`` of :attr:`policies`."""
        return np.asarray(self.scales_m)[np.asarray(index, dtype=np.int64) // len(self.base)]

    def base_index(self, index: IntArray) -> IntArray:
        """Base-palette index of the policies ``index`` of :attr:`policies`."""
        return np.asarray(index, dtype=np.int64) % len(self.base)

    def index(self, base_index: IntArray, scale_m: FloatArray) -> IntArray:
        """Index in :attr:`policies` of base policies ``base_index`` at scales ``scale_m`` (one per entry).

        Raises
        ------
        ValueError
            If a scale is not one of the rungs (within :data:`SCALE_RTOL`) or an index is out of range.
        """
        base_index = np.asarray(base_index, dtype=np.int64)
        scale = np.asarray(scale_m, dtype=float)
        if base_index.shape != scale.shape:
            raise ValueError(f"{base_index.shape} base indices but {scale.shape} scales")
        if base_index.size and (base_index.min() < 0 or base_index.max() >= len(self.base)):
            raise ValueError(f"base policy indices must lie in 0..{len(self.base) - 1}")
        rungs = np.asarray(self.scales_m, dtype=float)
        # the nearest rung of each scale, by a binary search of the sorted rungs (no K x R comparison table:
        # a building's library has millions of instances)
        order = np.argsort(rungs, kind="stable")
        ascending = rungs[order]
        above = np.clip(np.searchsorted(ascending, scale), 0, rungs.size - 1)
        below = np.clip(above - 1, 0, rungs.size - 1)
        nearer = np.where(np.abs(scale - ascending[below]) <= np.abs(scale - ascending[above]), below, above)
        rung = order[nearer]
        matched = np.abs(scale - rungs[rung]) <= SCALE_RTOL * rungs[rung]
        if not np.all(matched):
            odd = scale[~matched][0]
            raise ValueError(f"scale {odd:g} m is not a rung of the palette ({', '.join(f'{r:g}' for r in rungs)} m)")
        return rung.astype(np.int64) * len(self.base) + base_index
