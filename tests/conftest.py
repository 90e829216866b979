"""Shared fixtures: tiny scenarios written inline, so each test builds only what it needs."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

SMALL = textwrap.dedent(
    """
    # a small, fast box: fills a little in 2 s
    [jbox]
    width_m = 0.15
    inlet_height_m = 0.3
    inner_radius_m = 0.05
    outlet_height_m = 0.2
    wall_friction = 0.3

    [tow]
    segment_length_m = 0.01
    thickness_m = 0.004
    crimp_wavelength_m = 0.04
    crimp_amplitude_m = 0.003
    bending_stiffness = 2e-4
    linear_density_kg_per_m = 0.33
    friction = 0.5

    [emitter]
    speed_m_per_min = 30.0
    period_s = 2.0
    drop_height_m = 0.02

    [puller]
    speed_m_per_min = 30.0
    start_outlet_height_m = 0.0

    [solver]
    dt_s = 0.0008

    [run]
    sim_time_s = 2.0
    frame_interval_s = 0.25
    """
)


@pytest.fixture
def small_scenario(tmp_path: Path) -> Path:
    p = tmp_path / "small.toml"
    p.write_text(SMALL)
    return p


def write_scenario(tmp_path: Path, text: str, name: str = "s.toml") -> Path:
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p
