"""The parameter table (nhstudy.parameters) against the FMU's model description, and everything that
is derived from it: Case's defaults, the study file's defaults and checks, the CLI's options."""

from __future__ import annotations

import dataclasses
import math

import pytest
from click.testing import CliRunner

from nhstudy.case import Case
from nhstudy.cli import main
from nhstudy.fmu import model_description
from nhstudy.parameters import PARAMETERS, fmu_values
from nhstudy.study import load_study


def fmu_variables():
    return {v.name: v for v in model_description().modelVariables}


@pytest.mark.parametrize("parameter", PARAMETERS, ids=lambda p: p.field)
def test_table_matches_the_fmu(parameter):
    """Default, range, unit and type of each parameter are the FMU's (from variables.toml)."""
    variable = fmu_variables()[parameter.fmu]
    assert variable.causality == "parameter"
    assert float(variable.start) == pytest.approx(parameter.default, rel=1e-15)
    assert (variable.min is None) == (parameter.low is None) and (variable.max is None) == (parameter.high is None)
    if parameter.low is not None:
        assert float(variable.min) == pytest.approx(parameter.low, rel=1e-15, abs=0)
    if parameter.high is not None:
        assert float(variable.max) == pytest.approx(parameter.high, rel=1e-15, abs=0)
    assert (variable.unit or "") == parameter.unit
    assert (variable.type in ("Integer", "Int32")) == parameter.integer


def test_every_case_setting_is_in_the_table_and_defaults_agree():
    case = Case((0.1,) * 4, (0.2,) * 4)
    vectors = {"theta_start", "theta_goal", "b_initial", "disc_ratios"}
    scalar = {f.name for f in dataclasses.fields(Case)} - vectors - {"method"}
    assert scalar == {p.field for p in PARAMETERS}
    for parameter in PARAMETERS:
        assert getattr(case, parameter.field) == parameter.default
    assert set(fmu_values(case)) == {p.fmu for p in PARAMETERS}


def test_study_defaults_and_ranges_come_from_the_table(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text("[starts]\nlist_deg = [[5, 5, 5, 5]]\n[goals]\nlist_deg = [[15, 15, 15, 15]]\n")
    planned = load_study(path).case_at(0).case
    for parameter in PARAMETERS:
        assert getattr(planned, parameter.field) == pytest.approx(parameter.default, rel=1e-15)
    for parameter in (p for p in PARAMETERS if p.study_key and p.high is not None):
        section, key = parameter.study_key.split(".")
        beyond = parameter.from_si(parameter.high) + 1
        path.write_text(
            f"[{section}]\n{key} = {beyond}\n[starts]\nlist_deg = [[5, 5, 5, 5]]\n"
            "[goals]\nlist_deg = [[15, 15, 15, 15]]\n"
        )
        result = CliRunner().invoke(main, ["run", str(path), "-o", str(tmp_path / "out")])
        assert result.exit_code == 2 and f"{parameter.study_key} = " in result.stderr
        assert parameter.expectation() in result.stderr


def test_cli_defaults_come_from_the_table():
    options = {option.name: option for option in main.commands["plan"].params}
    for parameter in (p for p in PARAMETERS if p.option):
        option = options[parameter.option.lstrip("-").replace("-", "_")]
        # (--k takes one ratio or one per disc, as text)
        assert float(option.default) == pytest.approx(parameter.default_display, rel=1e-15)
        assert parameter.expectation() in option.help
    assert math.isclose(options["clearance"].default, 2.0)  # degrees at the CLI, rad in the table
