"""The scenario key reference is generated from the schema, and docs/scenario-keys.md is it."""

from __future__ import annotations

from pathlib import Path

from plaiting.scenario import SECTIONS
from plaiting.scenario_keys import key_rows, markdown, text_table, unit_of

DOC = Path(__file__).resolve().parent.parent / "docs" / "scenario-keys.md"


def test_every_schema_key_is_in_the_table_once():
    keys = [r["key"] for r in key_rows()]
    expected = [f"{s}.{k}" for s, m in SECTIONS.items() for k in m.model_fields]
    assert keys == expected and len(set(keys)) == len(keys)
    for r in key_rows():
        assert r["meaning"], f"{r['key']} has no description in the schema"


def test_rows_carry_unit_default_and_range_from_the_schema():
    rows = {r["key"]: r for r in key_rows()}
    w = rows["jbox.width_m"]
    assert (w["unit"], w["default"], w["range"]) == ("m", "0.2", "> 0, ≤ 2")
    assert rows["emitter.speed_m_per_min"]["unit"] == "m/min"
    assert rows["solver.broad_phase"]["range"] == "spatial_hash | bbtree"
    assert rows["run.feed_time_s"]["default"] == "unset"
    assert rows["tow.friction"]["unit"] == "1"
    assert unit_of("max_force_N", float) == "N" and unit_of("noise_deg", float) == "deg"


def test_compound_units_are_read_whole():
    # a torque per angle is not an angle, a torque not a length, a gain per second not a time
    rows = {r["key"]: r["unit"] for r in key_rows()}
    assert rows["tow.crimp_stiffness_N_m_per_rad"] == "N m/rad"
    assert rows["tow.crimp_yield_torque_N_m"] == "N m"
    assert rows["tow.bend_yield_torque_N_m"] == "N m"
    assert rows["level_control.ki_per_s"] == "1/s"
    assert rows["model1d.rho_loose_kg_per_m3"] == "kg/m³"
    assert rows["model1d.compaction_stress_Pa"] == "Pa"
    assert rows["continuum.plastic_viscosity_Pa_s"] == "Pa s"
    # a choice among names has no unit
    assert rows["tow.model"] == rows["puller.start"] == rows["model1d.density_law"] == ""


def test_doc_matches_the_schema():
    assert DOC.read_text() == markdown(), (
        "docs/scenario-keys.md is out of date: python -m plaiting.scenario_keys > "
        "docs/scenario-keys.md")


def test_text_table_for_one_section():
    t = text_table("puller")
    assert "puller.speed_m_per_min" in t and "jbox.width_m" not in t
