"""One home per job: one loader (the command line, plaiting.run and plaiting.Simulation refuse
the same scenarios with the same line) and one entry point for a run file's metrics."""

from __future__ import annotations

import pytest

import plaiting
from plaiting.cli import main
from plaiting.errors import InputError
from tests.conftest import SMALL, write_scenario


@pytest.fixture
def with_case_section(tmp_path):
    import plaiting.validation  # noqa: F401 - registers the cases' sections

    return write_scenario(tmp_path, SMALL + "\n[capstan]\nwrap_angle_deg = 90\n")


@pytest.mark.parametrize("extra,expect", [
    (None, "section [capstan] is not used by a J-box run"),
    ("emitter", "a run needs [tow] and [emitter] sections"),
])
def test_cli_and_api_refuse_the_same_scenarios(tmp_path, capsys, with_case_section, extra,
                                               expect):
    scn = with_case_section
    if extra == "emitter":  # no [emitter]: cut the section out
        text = scn.read_text()
        head, rest = text.split("[emitter]", 1)
        scn.write_text(head + "[" + rest.split("[", 1)[1])
    out = tmp_path / "r.h5"
    assert main(["run", str(scn), "-o", str(out)]) == 2
    cli_line = capsys.readouterr().err.strip()
    assert expect in cli_line
    with pytest.raises(InputError) as api:
        plaiting.run(scn, out)
    assert api.value.line() == cli_line
    with pytest.raises(InputError) as sim:
        plaiting.Simulation(str(scn))
    assert sim.value.line() == cli_line
    assert not out.exists()


def test_the_analysis_floor_has_no_second_entry_point():
    from plaiting.analysis import run_metrics

    assert not hasattr(run_metrics, "analyse_run")  # plaiting.metrics is the one
