"""What the standard and other importers expect of the FMU (issue 11): every variable readable
wherever reading is allowed, the model description's ranges the ones the FMU enforces, a complete
package, enumerations also as Integers, FMI 3 Model Exchange, and any communication grid."""

from __future__ import annotations

import math
import struct
import zipfile
import zlib

import numpy as np
import pytest
from conftest import builder
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Model, FMU2Slave
from fmpy.fmi3 import FMU3Model, FMU3Slave

from nhstudy import Case
from nhstudy.fmu import fmu_path

PLANT = ["phi", "theta1", "theta2", "theta3", "theta4"]


def open_fmu(version: int, interface: str, tmp_path):
    """A fresh instance through fmpy's classes; returns (fmu, model description)."""
    path = fmu_path(version)
    md = read_model_description(str(path))
    cls = {(2, "cs"): FMU2Slave, (2, "me"): FMU2Model, (3, "cs"): FMU3Slave, (3, "me"): FMU3Model}[version, interface]
    kind = md.coSimulation if interface == "cs" else md.modelExchange
    fmu = cls(
        guid=md.guid,
        unzipDirectory=extract(str(path), str(tmp_path / f"{version}{interface}")),
        modelIdentifier=kind.modelIdentifier,
        instanceName="conformance",
    )
    fmu.instantiate()
    return fmu, md


def read_everything(fmu, md, version: int) -> dict[str, float]:
    """Every declared variable, each through the getter of its type."""
    getters = (
        {"Real": fmu.getReal, "Integer": fmu.getInteger, "Enumeration": fmu.getInteger, "Boolean": fmu.getBoolean}
        if version == 2
        else {"Float64": fmu.getFloat64, "Int32": fmu.getInt32, "Enumeration": fmu.getInt64, "Boolean": fmu.getBoolean}
    )
    values = {}
    for kind, getter in getters.items():
        variables = [v for v in md.modelVariables if v.type == kind]
        for variable, value in zip(variables, getter([v.valueReference for v in variables]), strict=True):
            values[variable.name] = float(value)
    assert len(values) == len(md.modelVariables)
    return values


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("interface", ["cs", "me"])
def test_every_variable_reads_in_every_state_that_allows_it(version, interface, tmp_path):
    fmu, md = open_fmu(version, interface, tmp_path)
    starts = {
        v.name: float(v.start)
        for v in md.modelVariables
        if v.causality == "parameter" and v.start is not None and v.type not in ("Boolean",)
    }
    seen = []
    if version == 3:  # FMI 3 allows reading already while instantiated: the start values
        values = read_everything(fmu, md, version)
        assert {name: values[name] for name in starts} == starts
        seen.append(values)
    else:  # FMI 2 does not: refused with an error (the negative control of the state table)
        with pytest.raises(Exception, match="fmi2GetReal"):
            fmu.getReal([md.modelVariables[0].valueReference])
        fmu.reset()
    if version == 2:
        fmu.setupExperiment(startTime=0.0, stopTime=20.0)
        fmu.enterInitializationMode()
    else:
        fmu.enterInitializationMode(startTime=0.0, stopTime=20.0)
    seen.append(read_everything(fmu, md, version))
    fmu.exitInitializationMode()
    seen.append(read_everything(fmu, md, version))  # step mode, or event mode
    if interface == "cs":
        fmu.doStep(0.0, 20.0)
    else:
        if version == 2:
            fmu.newDiscreteStates()
        else:
            fmu.updateDiscreteStates()
        fmu.enterContinuousTimeMode()
        seen.append(read_everything(fmu, md, version))
        fmu.setTime(20.0)
    final = read_everything(fmu, md, version)
    fmu.terminate()
    seen += [final, read_everything(fmu, md, version)]
    fmu.freeInstance()
    for values in seen:
        reals = [values[v.name] for v in md.modelVariables if v.type in ("Real", "Float64")]
        assert np.all(np.isfinite(reals))
    if version == 3:
        assert final["time"] == 20.0
    if interface == "cs":
        assert abs(math.degrees(final["theta1"]) - 15.0) < 1e-6


def bounded_parameters(md):
    return [v for v in md.modelVariables if v.causality == "parameter" and (v.min is not None or v.max is not None)]


@pytest.mark.parametrize("version", [2, 3])
def test_model_description_ranges_are_the_ones_the_fmu_enforces(version, tmp_path):
    """At each declared bound and one step beyond it, the FMU accepts or refuses as the table in
    variables.toml says (open bounds refuse the bound itself): min/max in the model description
    and model.c's checks are one table, so they cannot drift."""
    fmu, md = open_fmu(version, "cs", tmp_path)
    spec = {v.name: v for v in builder().load_spec().variables}
    bounded = bounded_parameters(md)
    assert {v.name for v in bounded} >= {
        "k",
        "T",
        "joint_clearance",
        "theta1_start",
        "planner_method",
        "newton_max_iterations",
        "encoder_counts",
        "planner_method_number",
    }
    checked = 0
    for variable in bounded:
        integer = variable.type not in ("Real", "Float64")
        if version == 2:
            setter = fmu.setInteger if integer else fmu.setReal
        else:
            setter = {"Enumeration": fmu.setInt64, "Int32": fmu.setInt32}.get(variable.type, fmu.setFloat64)
        for bound, direction in ((variable.min, -1), (variable.max, 1)):
            if bound is None:
                continue
            bound = int(bound) if integer else float(bound)
            beyond = bound + direction if integer else bound + direction * max(1e-9, abs(bound) * 1e-12)
            side = "min" if direction < 0 else "max"
            open_bound = side in spec[variable.name].exclusive
            for value, accepted in ((bound, not open_bound), (beyond, False)):
                if variable.name == "encoder_counts" and value == 1:
                    accepted = False  # 1 to 3 counts are refused as well
                try:
                    setter([variable.valueReference], [value])
                    outcome = True
                except Exception as error:  # fmpy raises on an error status
                    assert variable.name in str(error) or "fmi" in str(error)
                    outcome = False
                    fmu.reset()
                assert outcome == accepted, (variable.name, value)
                checked += 1
    assert checked >= 4 * len(bounded) - 2 * sum(v.max is None for v in bounded)
    fmu.freeInstance()


@pytest.mark.parametrize("version", [2, 3])
def test_the_package_is_complete(version, monkeypatch, tmp_path):
    path = fmu_path(version)
    md = read_model_description(str(path))
    assert float(md.defaultExperiment.tolerance) == 1e-10 and float(md.defaultExperiment.stepSize) == 0.1
    assert md.author and md.license == "MIT" and "Copyright" in md.copyright
    assert md.generationDateAndTime == builder().RELEASE_DATE  # from the sources, not the clock
    units = {v.name: v.unit for v in md.modelVariables}
    assert [units[f"z{i}"] for i in range(1, 6)] == ["rad", None, None, None, "rad"]
    assert [units[f"b{i}"] for i in range(1, 6)] == ["rad/s", "1/s", "1/s2", "1/s3", "1/s4"]
    assert [units[f"b{i}_initial"] for i in range(1, 5)] == [units[f"b{i}"] for i in range(1, 5)]
    with zipfile.ZipFile(path) as archive:
        page = archive.read("documentation/index.html").decode()
        icon = archive.read("model.png" if version == 2 else "terminalsAndIcons/icon.png")
    for variable in md.modelVariables:
        if variable.name != "time":
            assert f"<td>{variable.name}</td>" in page.replace("&#x27;", "'")
    assert "Erratum" in page and "tracking_measured" in page
    assert icon[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = struct.unpack(">II", icon[16:24])
    assert (width, height) == (128, 128)
    pixels = zlib.decompress(icon[icon.index(b"IDAT") + 4 : -16])  # one IDAT, then CRC and IEND
    assert len(pixels) == height * (1 + 3 * width) and len(set(pixels)) > 3  # drawn, not blank
    # SOURCE_DATE_EPOCH (reproducible builds) sets the date instead of the release's.
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1700000000")
    assert builder().generation_date() == "2023-11-14T22:13:20Z"


@pytest.mark.parametrize("version", [2, 3])
def test_integer_stand_ins_for_the_enumerations(version):
    """ecos cannot set enumerations: planner_method_number and input_mode_number can, and win."""
    path = str(fmu_path(version))
    outputs = ["b1", "b2", "plan_iterations", "u1_command", "theta1"]
    default = simulate_fmu(path, stop_time=20.0, output=outputs)
    exact = simulate_fmu(path, stop_time=20.0, output=outputs, start_values={"planner_method": 2})
    number = simulate_fmu(path, stop_time=20.0, output=outputs, start_values={"planner_method_number": 2})
    assert default["plan_iterations"][-1] > 0 and exact["plan_iterations"][-1] == 0  # newton iterates
    assert default["b1"][-1] != exact["b1"][-1]
    for name in outputs:
        np.testing.assert_array_equal(number[name], exact[name])
    external = simulate_fmu(path, stop_time=2.0, output=["theta1"], start_values={"input_mode_number": 2})
    assert np.all(external["theta1"] == external["theta1"][0])  # external mode: no inputs, no motion


def test_fmi3_model_exchange_agrees_with_fmi2(fmu_file):
    """FMI 3 ME from the same core, under fmpy's CVode, against FMI 2 ME and the goal."""
    runs = [
        simulate_fmu(
            str(fmu_path(version)),
            fmi_type="ModelExchange",
            output=PLANT,
            output_interval=0.1,
            relative_tolerance=1e-10,
        )
        for version in (2, 3)
    ]
    for name in PLANT:
        np.testing.assert_array_equal(runs[0][name], runs[1][name])
    assert np.max(np.abs(np.degrees([runs[1][f"theta{j}"][-1] for j in range(1, 5)]) - 15.0)) < 1e-6


VIA = ([159.797, 70.461, 133.944, 16.491], [57.785, 122.415, 82.36, 152.377])


def grid_cases():
    """Seeded robust routes with a via joint among them, and an scp route."""
    cases = [
        Case.from_degrees(*VIA, method="robust"),  # a via route: two segments, joint at 10 s
        Case.from_degrees([30.6, 89.9, 106.2, 14.6], [33.7, 158.5, 21.3, 30.8], method="scp"),
    ]  # 32 segments
    rng = np.random.default_rng(11)
    cases += [Case.from_degrees(rng.uniform(10, 170, 4), rng.uniform(10, 170, 4), method="robust") for _ in range(3)]
    return cases


@pytest.mark.parametrize("interval", [1e-4, 1e-3, 7e-4, 0.013, 0.25, 1.0, 10.0 - 1e-11, 10.0 + 1e-11, 20.0 / 3.0, 20.0])
def test_any_communication_grid_gives_the_same_plant(manipulator, interval):
    """Planned mode steps the plant on its own steps and samples it by dense output: every grid,
    including one whose summed clock lands just short of or just past the via joint at 10 s, sees
    the plant of the default grid (within 1e-10 rad at common times) and ends at T exactly where
    the plan's verifying integration ended, to the bit."""
    for case in grid_cases():
        reference = manipulator.run(case, output_interval=0.1)
        if not reference.plan.feasible:
            continue
        fine = manipulator.run(case, output_interval=interval)
        assert np.max(np.abs(fine.error)) == pytest.approx(reference.plan.end_error, abs=0.0)
        np.testing.assert_array_equal(fine.theta_final, reference.theta_final)
        common = reference.trajectory.merge(fine.trajectory, on="time", suffixes=("", "_fine"))
        assert len(common) >= 1  # t = 0 at least (the grids near 10 s share no other time)
        for name in PLANT:
            assert np.max(np.abs(common[name] - common[f"{name}_fine"])) < 1e-10, (interval, name)
    segments = [manipulator.run(case, output_interval=20.0).plan.segments for case in grid_cases()[:2]]
    assert segments[0] == 2 and segments[1] > 2
