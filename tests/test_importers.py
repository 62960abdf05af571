"""Other importers and other FMI versions give the paper's Experiment 1 the same trajectories."""

from __future__ import annotations

import shutil
import zipfile

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from nhstudy.fmu import fmu_path

JOINTS = ["theta1", "theta2", "theta3", "theta4"]


@pytest.fixture(scope="module")
def fmi3_file():
    return fmu_path(3)


def test_fmi3_fmu_validates_and_describes_itself(fmi3_file):
    assert validate_fmu(str(fmi3_file)) == []
    md = read_model_description(str(fmi3_file))
    assert md.fmiVersion == "3.0" and md.coSimulation.canGetAndSetFMUstate
    variables = {v.name: v for v in md.modelVariables}
    assert variables["planner_method"].type == "Enumeration" and variables["newton_max_iterations"].type == "Int32"
    assert variables["theta1_start"].unit == "rad" and variables["theta1_start"].displayUnit == "deg"
    names = zipfile.ZipFile(fmi3_file).namelist()
    assert "sources/buildDescription.xml" in names and "sources/fmi3.c" in names
    assert read_model_description(str(fmi3_file)).guid != read_model_description(str(fmu_path(2))).guid


def test_fmi2_and_fmi3_co_simulation_agree_exactly(fmu_file, fmi3_file):
    two = simulate_fmu(str(fmu_file), output=JOINTS, output_interval=0.1)
    three = simulate_fmu(str(fmi3_file), output=JOINTS, output_interval=0.1)
    for name in JOINTS:
        np.testing.assert_array_equal(two[name], three[name])
    assert abs(np.degrees(three["theta1"][-1]) - 15.0) < 1e-5


def test_fmi3_bad_parameter_is_an_error_with_a_message(fmi3_file):
    messages = []
    with pytest.raises(Exception, match="fmi3SetFloat64"):
        simulate_fmu(str(fmi3_file), start_values={"k": -1.0}, logger=lambda *args: messages.append(args[-1].decode()))
    assert any("k = -1 (expected a number > 0)" in m for m in messages)


def test_fmi3_state_restores_a_bit_identical_continuation(fmi3_file, tmp_path):
    from fmpy.fmi3 import FMU3Slave

    md = read_model_description(str(fmi3_file))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU3Slave(
        guid=md.guid,
        unzipDirectory=extract(str(fmi3_file), str(tmp_path / "u")),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="three",
    )
    fmu.instantiate()
    fmu.enterInitializationMode(startTime=0.0, stopTime=20.0)
    fmu.exitInitializationMode()

    def run(t0: float) -> np.ndarray:
        rows = []
        for i in range(round((20.0 - t0) / 0.1)):
            fmu.doStep(t0 + i * 0.1, 0.1)
            rows.append(fmu.getFloat64([vr[n] for n in JOINTS]))
        return np.array(rows)

    for i in range(50):
        fmu.doStep(i * 0.1, 0.1)
    state = fmu.getFMUState()
    first = run(5.0)
    restored = fmu.deserializeFMUState(fmu.serializeFMUState(state))
    fmu.setFMUState(restored)
    np.testing.assert_array_equal(run(5.0), first)
    fmu.freeFMUState(state)
    fmu.freeFMUState(restored)
    fmu.terminate()
    fmu.freeInstance()


@pytest.mark.parametrize("version", [2, 3])
def test_source_fmu_compiled_by_fmpy_gives_the_same_results(version, tmp_path):
    """Delete the binary, let fmpy's own build support (CMake) compile sources/, and rerun."""
    pytest.importorskip("fmpy.build")
    if shutil.which("cmake") is None:
        pytest.skip("fmpy's build support needs cmake")
    from fmpy.build import build_platform_binary

    original = fmu_path(version)
    unzipped = tmp_path / "unzipped"
    with zipfile.ZipFile(original) as archive:
        archive.extractall(unzipped)
    shutil.rmtree(unzipped / "binaries")
    (tmp_path / "build").mkdir()
    build_platform_binary(str(unzipped.resolve()), build_dir=str(tmp_path / "build"))
    assert any((unzipped / "binaries").rglob("nhstudy.*"))
    rebuilt = tmp_path / "rebuilt.fmu"
    with zipfile.ZipFile(rebuilt, "w") as archive:
        for path in unzipped.rglob("*"):
            archive.write(path, path.relative_to(unzipped).as_posix())
    expected = simulate_fmu(str(original), output=JOINTS, output_interval=0.1)
    got = simulate_fmu(str(rebuilt), output=JOINTS, output_interval=0.1)
    for name in JOINTS:  # another compiler invocation (-O3) may round differently: allow 1e-12 rad
        np.testing.assert_allclose(got[name], expected[name], rtol=0, atol=1e-12)


def test_libcosim_reproduces_fmpy(fmu_file, tmp_path):
    """The Open Simulation Platform's libcosim: parameters before fmi2SetupExperiment, no stop time,
    loggingOn true; its time series drops the last sample from step 0, so read from step 1."""
    libcosim = pytest.importorskip("libcosimpy")
    del libcosim
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)
    md = read_model_description(str(fmu_file))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    execution = CosimExecution.from_step_size(step_size=int(0.1e9))  # nanoseconds
    index = execution.add_local_slave(local_slave=CosimLocalSlave(fmu_path=str(fmu_file), instance_name="arm"))
    observer = CosimObserver.create_time_series()
    execution.add_observer(observer=observer)
    execution.add_manipulator(manipulator=CosimManipulator.create_override())
    # Experiment 1 with a tighter Newton tolerance, set as initial values the libcosim way.
    execution.real_initial_value(index, vr["newton_tolerance"], 1e-12)
    for name in JOINTS:
        observer.start_time_series(index, value_reference=vr[name], variable_type=CosimVariableType.REAL)
    assert execution.simulate_until(target_time=int(20e9))
    reference = simulate_fmu(
        str(fmu_file), output=JOINTS, output_interval=0.1, start_values={"newton_tolerance": 1e-12}
    )
    for name in JOINTS:
        times, _, values = observer.time_series_real_samples(index, vr[name], from_step=1, sample_count=200)
        times = np.array(times) / 1e9
        assert len(values) == 200 and times[-1] == pytest.approx(20.0)
        np.testing.assert_allclose(values, np.interp(times, reference["time"], reference[name]), rtol=0, atol=1e-10)
    assert abs(np.degrees(values[-1]) - 15.0) < 1e-8


def test_fmi3_every_declared_variable_reads_time_included(fmi3_file, tmp_path):
    """fmusim reads every variable after initialization, `time` (value reference 0) too: FMI 3.0
    forbids only setting the independent variable (issue 11, finding 1). Setting it is refused."""
    from fmpy.fmi3 import FMU3Slave

    md = read_model_description(str(fmi3_file))
    fmu = FMU3Slave(
        guid=md.guid,
        unzipDirectory=extract(str(fmi3_file), str(tmp_path / "u")),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="reader",
    )
    fmu.instantiate()
    fmu.enterInitializationMode(startTime=0.0, stopTime=20.0)
    fmu.exitInitializationMode()
    fmu.doStep(0.0, 0.25)
    floats = [v.valueReference for v in md.modelVariables if v.type == "Float64"]
    assert 0 in floats
    values = fmu.getFloat64(floats)
    assert values[floats.index(0)] == 0.25
    with pytest.raises(Exception, match="fmi3SetFloat64"):
        fmu.setFloat64([0], [1.0])
    fmu.freeInstance()  # after an error status only freeing (or reset) is allowed
