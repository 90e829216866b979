"""Tow model keys: the default stays today's elastic sine crimp; the new keys are checked."""

from __future__ import annotations

import math

import pytest

from dem.chain import Crimp
from dem.hinges import CreaseCrimp
from plaiting.errors import InputError
from plaiting.scenario import load
from plaiting.sim.model import compile_model, max_joint_stiffness
from plaiting.sim.scene import build_scene
from tests.conftest import SMALL, write_scenario

CREASE = SMALL.replace("bending_stiffness = 2e-4", "bending_stiffness = 2e-4\n"
                       "crimp_stiffness_N_m_per_rad = 0.01")


def test_default_tow_is_the_elastic_sine_crimp(small_scenario):
    m = compile_model(load(small_scenario))
    assert m.scenario.tow.model == "elastic"
    assert isinstance(m.crimp, Crimp) and m.plastic is None
    assert build_scene(m).hinges is None
    assert max_joint_stiffness(m.scenario) == m.chain.joint_stiffness_N_m_per_rad


def test_crease_crimp_and_plastic_compile(tmp_path):
    text = CREASE.replace("crimp_stiffness_N_m_per_rad = 0.01",
                          "crimp_stiffness_N_m_per_rad = 0.01\nmodel = \"plastic\"\n"
                          "crimp_yield_torque_N_m = 0.002")
    m = compile_model(load(write_scenario(tmp_path, text)))
    assert isinstance(m.crimp, CreaseCrimp) and m.crimp.spacing == 2
    assert m.plastic.yield_crease_N_m == 0.002 and math.isinf(m.plastic.yield_soft_N_m)
    scene = build_scene(m)
    assert scene.hinges is not None
    assert max_joint_stiffness(m.scenario) == pytest.approx(0.01)


@pytest.mark.parametrize("extra,where", [
    ('model = "plastic"', "tow.model"),
    ("crimp_stiffness_N_m_per_rad = 0.01\ncrimp_wavelength_m = 0.05", "tow.crimp_wavelength_m"),
])
def test_bad_tow_model_keys_are_one_line_errors(tmp_path, extra, where):
    text = SMALL.replace("friction = 0.5\n", f"friction = 0.5\n{extra}\n", 1)
    text = text.replace("crimp_wavelength_m = 0.04\n", "", 1) if "wavelength" in extra \
        else text
    with pytest.raises(InputError) as e:
        load(write_scenario(tmp_path, text))
    assert where in e.value.line()


def test_stiff_creases_need_a_shorter_step(tmp_path):
    text = CREASE.replace("crimp_stiffness_N_m_per_rad = 0.01", "crimp_stiffness_N_m_per_rad = 5.0")
    with pytest.raises(InputError) as e:
        compile_model(load(write_scenario(tmp_path, text)))
    assert "bending spring" in e.value.line()


def test_elastic_model_ignores_yield_torques(tmp_path):
    text = SMALL.replace("friction = 0.5\n", "friction = 0.5\ncrimp_yield_torque_N_m = 0.01\n", 1)
    m = compile_model(load(write_scenario(tmp_path, text)))
    assert m.plastic is None
