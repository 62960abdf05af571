"""The FMU in other roles: Model Exchange, FMU states, interleaved instances."""

from __future__ import annotations

import contextlib
import struct

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Slave

PLANT = ["phi", "theta1", "theta2", "theta3", "theta4"]


def test_model_exchange_matches_co_simulation(fmu_file):
    """fmpy's CVode on the ME interface against the FMU's own integrator (CS), Experiment 1."""
    co = simulate_fmu(str(fmu_file), fmi_type="CoSimulation", output=PLANT, output_interval=0.1)
    me = simulate_fmu(
        str(fmu_file), fmi_type="ModelExchange", output=PLANT, output_interval=0.1, relative_tolerance=1e-10
    )
    keep = np.concatenate([np.diff(me["time"]) > 0, [True]])  # the time event at T repeats t = 20
    me = me[keep]
    np.testing.assert_allclose(me["time"], co["time"], atol=1e-12)
    worst = max(np.max(np.abs(me[name] - co[name])) for name in PLANT)
    assert worst < 1e-7  # measured 6.4e-9 rad at CVode rtol 1e-10
    assert abs(np.degrees(me["theta1"][-1]) - 15.0) < 1e-5


def test_model_exchange_derivatives_are_eq2(fmu_file, tmp_path):
    md = read_model_description(str(fmu_file))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    from fmpy.fmi2 import FMU2Model

    fmu = FMU2Model(
        guid=md.guid,
        unzipDirectory=extract(str(fmu_file), str(tmp_path / "me")),
        modelIdentifier=md.modelExchange.modelIdentifier,
        instanceName="me",
    )
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    info = fmu.newDiscreteStates()
    assert info[4] and info[5] == pytest.approx(20.0)  # the horizon is a time event
    fmu.enterContinuousTimeMode()
    x = np.array([0.3, 0.4, 0.5, 0.6, 0.7])
    fmu.setTime(3.0)
    fmu.setContinuousStates(np.ctypeslib.as_ctypes(x), 5)
    dx = np.zeros(5)
    fmu.getDerivatives(np.ctypeslib.as_ctypes(dx), 5)
    u1, u2 = fmu.getReal([vr["u1_command"], vr["u2_command"]])
    k = 0.5844
    np.testing.assert_allclose(
        dx, [u1, u2, k * np.cos(x[1]) * u1, k * np.cos(x[2]) * u1, k * np.cos(x[3]) * u1], rtol=1e-15
    )
    np.testing.assert_allclose(fmu.getReal([vr[f"der({n})"] for n in PLANT]), dx, rtol=1e-15)
    fmu.terminate()
    fmu.freeInstance()


def slave(fmu_file, tmp_path, name: str) -> tuple[FMU2Slave, dict[str, int]]:
    md = read_model_description(str(fmu_file))
    fmu = FMU2Slave(
        guid=md.guid,
        unzipDirectory=extract(str(fmu_file), str(tmp_path / name)),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName=name,
    )
    fmu.instantiate()
    return fmu, {v.name: v.valueReference for v in md.modelVariables}


def start(fmu: FMU2Slave, vr: dict[str, int], goal_deg: float = 15.0) -> None:
    fmu.setReal([vr[f"theta{j}_goal"] for j in range(1, 5)], [np.radians(goal_deg)] * 4)
    fmu.setupExperiment(startTime=0.0, stopTime=20.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()


def run_to(fmu: FMU2Slave, vr: dict[str, int], t0: float, t1: float, step: float = 0.1) -> np.ndarray:
    rows = []
    for i in range(round((t1 - t0) / step)):
        fmu.doStep(t0 + i * step, step)
        rows.append(fmu.getReal([vr[n] for n in PLANT]))
    return np.array(rows)


def test_fmu_state_restores_a_bit_identical_continuation(fmu_file, tmp_path):
    fmu, vr = slave(fmu_file, tmp_path, "state")
    start(fmu, vr)
    run_to(fmu, vr, 0.0, 5.0)
    state = fmu.getFMUstate()
    first = run_to(fmu, vr, 5.0, 20.0)
    fmu.setFMUstate(state)
    second = run_to(fmu, vr, 5.0, 20.0)
    np.testing.assert_array_equal(first, second)
    serialized = fmu.serializeFMUstate(state)
    fmu.freeFMUstate(state)
    # A second instance picks the serialized state up and continues identically.
    other, _ = slave(fmu_file, tmp_path, "other")
    restored = other.deSerializeFMUstate(serialized)
    other.setFMUstate(restored)
    np.testing.assert_array_equal(run_to(other, vr, 5.0, 20.0), first)
    other.freeFMUstate(restored)
    for instance in (fmu, other):
        instance.terminate()
        instance.freeInstance()


def test_corrupt_serialized_state_is_refused(fmu_file, tmp_path):
    fmu, vr = slave(fmu_file, tmp_path, "corrupt")
    start(fmu, vr)
    serialized = bytearray(fmu.serializeFMUstate(fmu.getFMUstate()))
    serialized[0] ^= 0xFF
    with pytest.raises(Exception, match="fmi2DeSerializeFMUstate"):
        fmu.deSerializeFMUstate(bytes(serialized))
    with pytest.raises(Exception, match="fmi2DeSerializeFMUstate"):
        fmu.deSerializeFMUstate(bytes(serialized[:-1]))
    fmu.freeInstance()


def test_state_bytes_corrupted_anywhere_never_crash(fmu_file, tmp_path):
    """Bytes that keep the header intact but carry garbage elsewhere (here: every 4-byte word of a
    route-planning state in turn, set to 0x7fffffff) are refused, or restored and stepped, with a
    status: never a read out of bounds (CI runs this under ASan) or a step that runs away."""
    fmu, vr = slave(fmu_file, tmp_path, "garbage")
    fmu.setInteger([vr["planner_method"]], [4])  # robust: a route of many segments
    fmu.setReal([vr[f"theta{j}_start"] for j in range(1, 5)], list(np.radians([66.8, 136.5, 154.8, 38.4])))
    fmu.setReal([vr[f"theta{j}_goal"] for j in range(1, 5)], list(np.radians([26.5, 169.0, 87.2, 127.0])))
    fmu.setupExperiment(startTime=0.0, stopTime=20.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmu.doStep(0.0, 1.0)
    good = bytes(fmu.serializeFMUstate(fmu.getFMUstate()))
    refused = restored = 0
    for offset in range(64, len(good) - 4, 4):  # the header (magic, size, GUID) stays intact
        corrupted = good[:offset] + struct.pack("<i", 0x7FFFFFFF) + good[offset + 4 :]
        try:
            state = fmu.deSerializeFMUstate(corrupted)
        except Exception:  # fmpy raises a plain Exception for fmi2Error
            refused += 1
            continue
        restored += 1
        with contextlib.suppress(Exception):  # an error status is an answer
            fmu.setFMUstate(state)
            fmu.doStep(1.0, 0.5)
            fmu.getReal([vr["theta1"], vr["u2_command"], vr["z3"]])
        fmu.freeFMUstate(state)
    assert refused > 0 and restored > 0
    fmu.freeInstance()


def test_instances_stepped_alternately_match_alone(fmu_file, tmp_path):
    a, vr = slave(fmu_file, tmp_path, "a")
    b, _ = slave(fmu_file, tmp_path, "b")
    start(a, vr, 15.0)
    start(b, vr, 25.0)
    rows_a, rows_b = [], []
    for i in range(200):
        a.doStep(i * 0.1, 0.1)
        b.doStep(i * 0.1, 0.1)
        rows_a.append(a.getReal([vr[n] for n in PLANT]))
        rows_b.append(b.getReal([vr[n] for n in PLANT]))
    alone_a, _ = slave(fmu_file, tmp_path, "alone_a")
    start(alone_a, vr, 15.0)
    np.testing.assert_array_equal(np.array(rows_a), run_to(alone_a, vr, 0.0, 20.0))
    alone_b, _ = slave(fmu_file, tmp_path, "alone_b")
    start(alone_b, vr, 25.0)
    np.testing.assert_array_equal(np.array(rows_b), run_to(alone_b, vr, 0.0, 20.0))
    for instance in (a, b, alone_a, alone_b):
        instance.freeInstance()
