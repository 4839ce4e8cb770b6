"""Failure bounds and plant sweeps: the statistics against the binomial law, the sweep parser against its grammar."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.stats import binom

from ballbotnav.errors import ConfigError
from ballbotnav.model.params import BallbotParams
from ballbotnav.policies.robustness import parse_sweep, plant_of
from ballbotnav.policies.tasks import CONFIDENCE, failure_bound

BOUND_TOL = 1e-9
RELATIVE_TOL = 1e-12


@given(samples=st.integers(1, 5000), data=st.data())
def test_failure_bound_is_the_clopper_pearson_bound(samples: int, data: st.DataObject) -> None:
    """At the bound, seeing at most the observed failures has probability 1 - confidence (binomial CDF)."""
    failures = data.draw(st.integers(0, samples - 1))
    bound = failure_bound(failures, samples)
    assert 0.0 < bound < 1.0
    assert binom.cdf(failures, samples, bound) == pytest.approx(1.0 - CONFIDENCE, abs=BOUND_TOL)


@pytest.mark.parametrize("samples", [100, 240, 1000, 10_000])
def test_zero_failures_give_about_three_over_n(samples: int) -> None:
    bound = failure_bound(0, samples)
    assert bound == pytest.approx(1.0 - 0.05 ** (1.0 / samples), rel=RELATIVE_TOL)
    assert bound == pytest.approx(-math.log(0.05) / samples, rel=0.02)  # the "rule of three"


def test_failure_bound_edges() -> None:
    assert failure_bound(0, 0) == 1.0 and failure_bound(5, 5) == 1.0
    assert failure_bound(0, 240) < failure_bound(1, 240) < failure_bound(10, 240)
    with pytest.raises(ValueError):
        failure_bound(0, 10, confidence=1.0)


def test_sweep_terms_relative_and_absolute() -> None:
    design = BallbotParams()
    plants = parse_sweep(["body_mass_kg=-10%,+10%", "com_height_m=0.72"], design)
    assert [p.label for p in plants] == ["body_mass_kg-10%", "body_mass_kg+10%", "com_height_m=0.72"]
    assert plants[0].value == pytest.approx(0.9 * design.body_mass_kg, rel=RELATIVE_TOL)
    assert plants[1].value == pytest.approx(1.1 * design.body_mass_kg, rel=RELATIVE_TOL)
    heavy = plant_of(plants[1], design)
    assert heavy.body_mass_kg == pytest.approx(plants[1].value) and heavy.com_height_m == design.com_height_m


@pytest.mark.parametrize(
    "spec",
    ["body_mass_kg", "body_mass_kg=", "mass=+10%", "body_mass_kg=ten", "body_mass_kg=+10%%", "body_mass_kg=-200%"],
)
def test_bad_sweep_terms_are_config_errors(spec: str) -> None:
    with pytest.raises(ConfigError, match="plant-sweep"):
        for variation in parse_sweep([spec], BallbotParams()):
            plant_of(variation, BallbotParams())  # -200 % makes a negative mass: refused as a config value


@given(st.text(max_size=40))
def test_sweep_parser_never_raises_anything_but_config_errors(text: str) -> None:
    try:
        parse_sweep([text], BallbotParams())
    except ConfigError:
        pass
