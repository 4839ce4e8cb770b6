"""The ``model`` config section."""

from __future__ import annotations

import pytest

from ballbotnav.config import parse_section
from ballbotnav.errors import ConfigError
from ballbotnav.model.params import BallbotParams


def test_defaults_are_the_cmu_values() -> None:
    p = BallbotParams()
    assert (p.ball_radius_m, p.ball_mass_kg, p.ball_inertia_kgm2) == (0.1058, 2.44, 0.0174)
    assert (p.body_mass_kg, p.com_height_m) == (51.66, 0.69)
    assert (p.body_inertia_xx_kgm2, p.body_inertia_yy_kgm2, p.body_inertia_zz_kgm2) == (12.59, 12.48, 0.66)
    assert (p.coulomb_friction_nm, p.viscous_friction_nms, p.gravity_m_s2) == (3.82, 3.68, 9.81)
    assert p.inner_period_s == pytest.approx(0.002)
    assert p.footprint_radius_m == 0.25


def test_parse_overrides_and_rejects() -> None:
    p = parse_section(BallbotParams, {"body_mass_kg": 40}, source="c.yaml", path="model")
    assert p.body_mass_kg == 40.0
    with pytest.raises(ConfigError, match=r"c.yaml: model.ball_radius_m"):
        parse_section(BallbotParams, {"ball_radius_m": -1}, source="c.yaml", path="model")
    with pytest.raises(ConfigError, match="unknown key 'model.radius'"):
        parse_section(BallbotParams, {"radius": 1}, source="c.yaml", path="model")
    with pytest.raises(ConfigError, match="primitive_lean_limit_deg"):
        parse_section(BallbotParams, {"primitive_lean_limit_deg": 12}, source="c.yaml", path="model")


def test_planar_constants() -> None:
    p = BallbotParams()
    a, b, c = p.planar_constants("y")
    assert a == pytest.approx(0.0174 + (2.44 + 51.66) * 0.1058**2)
    assert b == pytest.approx(51.66 * 0.1058 * 0.69)
    assert c == pytest.approx(12.59 + 51.66 * 0.69**2)
    assert p.planar_constants("x")[2] == pytest.approx(12.48 + 51.66 * 0.69**2)
    # steady lean -> ball acceleration, DESIGN.md §2
    assert b * p.gravity_m_s2 / (a + b) == pytest.approx(8.42, abs=5e-3)
