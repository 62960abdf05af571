"""Run cases through the FMU with fmpy: load and instantiate once, reset per case.

The stepping loop calls the FMI functions through ctypes with preallocated buffers; fmpy's
per-call list conversions would otherwise cost more than the model itself.
"""

from __future__ import annotations

import contextlib
import ctypes
import math
import shutil
import tempfile
import time
from collections.abc import Iterable
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from fmpy import extract
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2Component,
    fmi2Real,
    fmi2ValueReference,
)

from nhstudy.case import JOINTS, MAX_SAMPLES, METHODS, Case, CaseResult, PlanOutcome
from nhstudy.errors import FMUError
from nhstudy.fmu import fmu_path, joint_count, loop_library_path, model_description
from nhstudy.loop_step import MAX_AUGMENTED, MAX_COMPOSED_SUBSTEPS, composed_step
from nhstudy.parameters import fmu_values

FMI2_ERROR = 3
_STATUS = ["OK", "Warning", "Discard", "Error", "Fatal", "Pending"]
_libc_calloc = ctypes.CDLL(None).calloc
_libc_calloc.restype = ctypes.c_void_p
_libc_calloc.argtypes = [ctypes.c_size_t, ctypes.c_size_t]
_libc_free = ctypes.CDLL(None).free
_libc_free.argtypes = [ctypes.c_void_p]


class Manipulator:
    """One FMU instance that runs many cases; use as a context manager or call close().

    joints: the manipulator's n, which picks the FMU (ignored with an explicit path, whose model
    description says its n: the `joints` attribute).
    """

    def __init__(self, path: Path | str | None = None, instance_name: str = "nhstudy", joints: int = JOINTS) -> None:
        self.path = Path(path) if path else fmu_path(joints=joints)
        self.description = model_description(self.path)
        self.joints = joint_count(self.description)
        self._unzip_dir = tempfile.mkdtemp(prefix="nhstudy-fmu-")
        extract(str(self.path), self._unzip_dir)
        variables = self.description.modelVariables
        self.vr = {v.name: v.valueReference for v in variables}
        self.output_names = [
            v.name for v in variables if v.causality == "output" and v.type == "Real" and v.variability == "continuous"
        ]
        self.messages: list[str] = []
        # While run_summaries runs a batch, the native loop writes the case it is at here, and
        # the logger files each message under that case.
        self._batch_case = ctypes.c_int(-1)
        self._batch_messages: list[list[str]] = []

        def log(_env: Any, _name: Any, status: int, _category: Any, message: bytes) -> None:
            text = f"{_STATUS[status] if 0 <= status < 6 else status}: {message.decode('utf-8', 'replace')}"
            at = self._batch_case.value
            (self._batch_messages[at] if 0 <= at < len(self._batch_messages) else self.messages).append(text)

        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = fmi2CallbackLoggerTYPE(log)
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(_libc_calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(_libc_free)
        self._fmu = FMU2Slave(
            guid=self.description.guid,
            unzipDirectory=self._unzip_dir,
            modelIdentifier=self.description.coSimulation.modelIdentifier,
            instanceName=instance_name,
        )
        self._fmu.instantiate(callbacks=self._callbacks, loggingOn=False)
        self._fresh = True
        dll = self._fmu.dll
        # Each case makes about ten FMI calls; fmpy's wrappers convert lists and check every
        # call in Python, which cost as much as the model's own work for a short case. These are
        # the same C functions with their argument types declared once.
        self._fmi = {name: _bind(dll, name, argtypes) for name, argtypes in _SIGNATURES.items()}
        self._kinds = {v.name: _KIND[v.type] for v in variables if v.type in _KIND}
        self._layouts: dict[tuple[str, ...], _Layout] = {}
        n = self.joints
        self._plan_reads = (
            self._buffer("real", [*[f"b{i}" for i in range(1, n + 1)], *_PLAN_REALS]),
            self._buffer("integer", ["plan_iterations", "plan_root_count", "plan_segments"]),
            self._buffer("boolean", ["plan_converged", "plan_feasible", "plan_homing"]),
        )
        self._do_step, self._get_real = self._fmi["fmi2DoStep"], self._fmi["fmi2GetReal"]
        self._output_vrs = (fmi2ValueReference * len(self.output_names))(*[self.vr[name] for name in self.output_names])
        self._loop_functions = tuple(
            ctypes.cast(self._fmi[name], ctypes.c_void_p) for name in ("fmi2DoStep", "fmi2GetReal", "fmi2SetReal")
        )
        self._case_functions = _CaseFunctions(
            *[ctypes.cast(self._fmi[name], ctypes.c_void_p).value for name in _BATCH_CALLS]
        )

    # -- FMI calls with errors turned into exceptions that carry the FMU's message -------------

    def _check(self, status: int, call: str) -> None:
        if status >= FMI2_ERROR:
            errors = [m for m in self.messages if m.startswith(("Error", "Fatal"))]
            self._fresh = False
            raise FMUError(errors[-1].split(": ", 1)[1] if errors else f"{call} returned {_STATUS[status]}")

    def _check_joints(self, case: Case) -> None:
        if case.joints != self.joints:
            raise FMUError(f"the case has {case.joints} joints but this FMU was built for {self.joints}")

    def _call(self, name: str, *args: Any) -> int:
        status = self._fmi[name](self._fmu.component, *args)
        self._check(status, name)
        return int(status)

    def _set(self, values: dict[str, float | int]) -> None:
        """One fmi2SetReal and one fmi2SetInteger for all values: per-call overhead dominates."""
        layout = self._layout_of(values)
        reals, integers = _checked_values(layout, values)
        if layout.reals:
            self._call("fmi2SetReal", layout.real_vrs, len(layout.reals), (fmi2Real * len(reals))(*reals))
        if layout.integers:
            self._call("fmi2SetInteger", layout.integer_vrs, len(integers), (ctypes.c_int * len(integers))(*integers))

    def _layout_of(self, values: dict[str, float | int]) -> _Layout:
        keys = tuple(values)
        layout = self._layouts.get(keys)
        if layout is None:
            layout = self._layouts[keys] = self._layout(keys)
        return layout

    def _layout(self, keys: tuple[str, ...]) -> _Layout:
        """Which of these variables are Reals and which Integers (enumerations included), with
        their value references: worked out once per set of names."""
        unknown = [name for name in keys if self._kinds.get(name) not in ("real", "integer")]
        if unknown:
            raise FMUError(f"{unknown[0]}: not a Real or Integer variable of this FMU")
        reals = tuple(name for name in keys if self._kinds[name] == "real")
        integers = tuple(name for name in keys if self._kinds[name] == "integer")
        return _Layout(
            reals=reals,
            integers=integers,
            real_vrs=(fmi2ValueReference * len(reals))(*[self.vr[name] for name in reals]),
            integer_vrs=(fmi2ValueReference * len(integers))(*[self.vr[name] for name in integers]),
        )

    def _buffer(self, kind: str, names: Iterable[str]) -> tuple[str, Any, int, Any]:
        """A getter call's arguments, allocated once: (function, value references, count, values)."""
        names = list(names)
        value_type = fmi2Real if kind == "real" else ctypes.c_int
        getter = {"real": "fmi2GetReal", "integer": "fmi2GetInteger", "boolean": "fmi2GetBoolean"}[kind]
        vrs = (fmi2ValueReference * len(names))(*[self.vr[name] for name in names])
        return getter, vrs, len(names), (value_type * len(names))()

    def _read(self, buffer: tuple[str, Any, int, Any]) -> list[Any]:
        getter, vrs, count, values = buffer
        self._call(getter, vrs, count, values)
        return list(values)

    def _get(self, kind: str, names: Iterable[str]) -> list[Any]:
        return self._read(self._buffer(kind, names))

    @staticmethod
    def parameters_for(case: Case, input_mode: str = "planned", path: Path | None = None) -> dict[str, float | int]:
        """The FMU parameter values for a case, enumerations by their modelDescription values.

        ``path``: the FMU whose enumerations count (default: the default FMU, built if missing).
        """
        values: dict[str, float | int] = {
            **fmu_values(case),  # the scalar settings, by the parameter table
            "planner_method": _enumeration("PlannerMethod", path)[case.method],
            "input_mode": _enumeration("InputMode", path)[input_mode],
        }
        for j in range(case.joints):
            values[f"theta{j + 1}_start"] = float(case.theta_start[j])
            values[f"theta{j + 1}_goal"] = float(case.theta_goal[j])
            values[f"b{j + 1}_initial"] = float(case.b_initial[j])
        for i, ratio in enumerate(case.disc_ratios):  # none: 0 each, which the FMU reads as k
            values[f"k{i + 1}"] = ratio
        return values

    def run(
        self, case: Case, output_interval: float = 0.1, stop_time: float | None = None, native: bool = True
    ) -> CaseResult:
        """Plan and simulate one case: the plant integrated by the FMU from 0 to stop_time (default T).

        native=False makes the FMI calls from Python instead of the native loop (the same calls,
        the same results).
        """
        stop = case.T if stop_time is None else stop_time
        if not (output_interval > 0 and math.isfinite(output_interval)):
            raise FMUError(f"output_interval = {output_interval} (expected a number > 0)")
        if stop_time is not None and not (stop_time > 0 and math.isfinite(stop_time)):
            raise FMUError(f"stop_time = {stop_time} (expected a time > 0 s)")
        # Bounded before the FMU plans, and before allocating: a sweep's stretched horizon (the
        # shortest T within tiny speed limits) can be far longer than any T its study checked.
        # (A T that is no time at all is the FMU's to refuse, by its name, at initialization.)
        steps = max(1, math.ceil(stop / output_interval - 1e-9)) if stop > 0 and math.isfinite(stop) else 1
        if steps > MAX_SAMPLES:
            raise FMUError(
                f"output_interval = {output_interval:g} s gives {steps:,} samples over {stop:g} s "
                f"(expected at most {MAX_SAMPLES:,})"
            )
        times = np.minimum(np.arange(steps + 1) * output_interval, stop)
        if native:  # the whole case in the native loop: the same calls, no Python between them
            self._check_joints(case)
            given = [self.parameters_for(case, "planned", self.path)]
            ((outcome, _),) = self._run_batch([case], given, times[np.newaxis, :], np.array([stop]))
            if isinstance(outcome, FMUError):
                raise outcome
            return outcome
        plan = self.start(case, stop_time=stop)
        samples = np.empty((steps + 1, len(self.output_names) + 1))
        samples[:, 0] = times
        self._step_python(samples)
        self._call("fmi2Terminate")
        return CaseResult(
            case=case, plan=plan, columns=["time", *self.output_names], samples=samples, messages=list(self.messages)
        )

    # -- stepping one case by hand, for co-simulation masters ---------------------------------------

    def start(
        self,
        case: Case,
        input_mode: str = "planned",
        stop_time: float | None = None,
        overrides: dict[str, float | int] | None = None,
    ) -> PlanOutcome:
        """Reset, set the case's parameters, initialize (the FMU plans): ready to step from t = 0.

        overrides: further FMU parameters by name (floats for Reals, ints for Integers), e.g. the
        tracking controller's.
        """
        self._check_joints(case)
        self.messages.clear()
        if not self._fresh:
            self._call("fmi2Reset")
        self._fresh = False
        self._set({**self.parameters_for(case, input_mode, self.path), **(overrides or {})})
        self._call("fmi2SetupExperiment", 0, 0.0, 0.0, int(stop_time is not None), float(stop_time or 0.0))
        self._call("fmi2EnterInitializationMode")
        self._call("fmi2ExitInitializationMode")
        return self._read_plan(case.method)

    def step(self, time: float, step: float) -> None:
        self._check(self._do_step(self._fmu.component, time, step, 1), "fmi2DoStep")

    def read(self, names: list[str]) -> list[float]:
        """Current values of Real variables."""
        return self._get("real", names)

    def read_integers(self, names: list[str]) -> list[int]:
        return [int(v) for v in self._get("integer", names)]

    def read_booleans(self, names: list[str]) -> list[bool]:
        return [bool(v) for v in self._get("boolean", names)]

    def set_inputs(self, u1: float, u2: float) -> None:
        self._set({"u1_external": float(u1), "u2_external": float(u2)})

    def closed_loop(
        self,
        motors: tuple[MotorModel, MotorModel],
        step: float,
        steps: int,
        samples: list[str],
        references_from: tuple[str, str] = ("u1_reference", "u2_reference"),
        deviation: bool = False,
        once: tuple[int, list[str]] = (0, []),
    ) -> ClosedLoopRun:
        """Step the started FMU with two digital motor loops, natively.

        The loops follow the outputs `references_from` (the tracking controller's references, or
        the plan's u1_command, u2_command with `deviation`: the FMU in input mode deviation then
        gets the motors' mean speeds less the commands). The Real outputs `samples` are read at
        every k * step; `once` = (k, names): outputs read at step k only (those that cost a
        computation, such as the chained coordinates).
        """
        if steps < 1 or steps > MAX_SAMPLES:
            raise FMUError(f"closed loop: {steps:,} steps (expected 1 to {MAX_SAMPLES:,})")
        names = [*references_from, *samples]
        read = np.zeros((steps + 1, len(names)))
        actual = np.zeros((steps + 1, 2))
        once_index, once_names = once
        once_values = np.zeros(len(once_names))
        stats = np.zeros(2)
        completed = ctypes.c_size_t(0)
        sample_vr = (fmi2ValueReference * len(names))(*[self.vr[name] for name in names])
        once_vr = (fmi2ValueReference * max(1, len(once_names)))(*[self.vr[name] for name in once_names])
        pair = (MotorModel * 2)(*motors)
        status = _closed_loop()(
            *self._loop_functions,
            self._fmu.component,
            pair,
            float(step),
            int(steps),
            (fmi2ValueReference * 2)(self.vr["u1_external"], self.vr["u2_external"]),
            int(deviation),
            sample_vr,
            len(names),
            read.ctypes.data,
            actual.ctypes.data,
            int(once_index),
            once_vr,
            len(once_names),
            once_values.ctypes.data,
            stats.ctypes.data,
            ctypes.byref(completed),
        )
        self._check(status, "fmi2DoStep (native closed loop)")
        return ClosedLoopRun(read[:, :2], actual, read[:, 2:], once_values, float(stats[0]), float(stats[1]))

    def save_state(self) -> Any:
        """An FMU state to return to with restore_state (fmi2GetFMUstate)."""
        return self._fmu.getFMUstate()

    def restore_state(self, state: Any) -> None:
        self._fmu.setFMUstate(state)
        self._fresh = False

    def free_state(self, state: Any) -> None:
        self._fmu.freeFMUstate(state)

    def _step_python(self, samples: np.ndarray) -> None:
        """Step through samples[:, 0], filling the other columns: one ctypes call per FMI call."""
        times = samples[:, 0].tolist()
        width = samples.shape[1] - 1
        component, vrs = self._fmu.component, self._output_vrs
        row = samples.shape[1] * 8
        address = samples.ctypes.data + 8
        self._check(self._get_real(component, vrs, width, address), "fmi2GetReal")
        for i in range(len(times) - 1):
            address += row
            self._check(self._do_step(component, times[i], times[i + 1] - times[i], 1), "fmi2DoStep")
            self._check(self._get_real(component, vrs, width, address), "fmi2GetReal")

    def _read_plan(self, method: str) -> PlanOutcome:
        reals_buffer, integers_buffer, booleans_buffer = self._plan_reads
        return self._plan_outcome(
            method, self._read(reals_buffer), self._read(integers_buffer), self._read(booleans_buffer)
        )

    def _plan_outcome(self, method: str, reals: list[float], integers: list[int], booleans: list[int]) -> PlanOutcome:
        """The plan from the values of _plan_reads' variables, in their order (Python floats and ints,
        as ctypes arrays and tolist give them)."""
        n = self.joints
        iterations, roots, segments = integers
        converged, feasible, homing = booleans
        s, residual, margin, u1_max, u2_max, horizon_min, end_error, min_sin, wheel_travel = reals[n:]
        return PlanOutcome(
            method=method,
            converged=bool(converged),
            feasible=bool(feasible),
            iterations=iterations,
            residual=residual,
            b=tuple(reals[:n]),
            s=s,
            root_count=roots,
            domain_margin=margin,
            max_abs_u=(u1_max, u2_max),
            horizon_min=horizon_min,
            end_error=end_error,
            min_sin=min_sin,
            segments=segments,
            homing=bool(homing),
            wheel_travel=wheel_travel,
        )

    def run_summaries(self, cases: list[Case]) -> list[tuple[CaseResult | FMUError, float]]:
        """Each case as run(case, output_interval=case.T) would give it, or the FMUError it would
        raise, with the wall time of its FMI calls (s): one native loop over the batch makes the
        same calls in the same order, without Python between them.

        Parameters
        ----------
        cases : list of Case
            Cases of this FMU's joint count (those that set the same parameters, e.g. all with
            one k or all with a ratio per disc, go in one batch).

        Returns
        -------
        list of (CaseResult or FMUError, float)
            In the order of `cases`.
        """
        if not cases:
            return []
        for case in cases:
            self._check_joints(case)
            if not (case.T > 0 and math.isfinite(case.T)):  # run() refuses it before any call
                raise FMUError(f"output_interval = {case.T} (expected a number > 0)")
        given = [self.parameters_for(case, "planned", self.path) for case in cases]
        results: list[tuple[CaseResult | FMUError, float]] = []
        first = 0
        for last in range(1, len(cases) + 1):  # runs of cases that set the same parameters
            if last == len(cases) or tuple(given[last]) != tuple(given[first]):
                stops = np.array([case.T for case in cases[first:last]], dtype=float)
                times = np.column_stack([np.zeros_like(stops), stops])  # one step over the horizon
                results += self._run_batch(cases[first:last], given[first:last], times, stops)
                for case in cases[len(results) : last]:  # after a fatal status: one at a time
                    started = time.perf_counter()
                    try:
                        outcome: CaseResult | FMUError = self.run(case, output_interval=case.T)
                    except FMUError as error:
                        outcome = error
                    results.append((outcome, time.perf_counter() - started))
                first = last
        return results

    def _run_batch(
        self, cases: list[Case], given: list[dict[str, float | int]], times: np.ndarray, stops: np.ndarray
    ) -> list[tuple[CaseResult | FMUError, float]]:
        """The cases through the native loop: case i with parameters given[i], stop time stops[i] and
        communication points times[i] (from 0). After a fatal status the loop ends: the cases it ran,
        in order (the rest are the caller's)."""
        count, points = times.shape
        self.messages = []  # (a case refused before any call leaves none of the last case's)
        layout = self._layout_of(given[0])
        reals, integers = [], []
        for values in given:
            case_reals, case_integers = _checked_values(layout, values)
            reals += case_reals
            integers += case_integers
        real_values = np.array(reals, dtype=float)
        integer_values = np.array(integers, dtype=np.intc)
        times = np.ascontiguousarray(times, dtype=float)
        stops = np.ascontiguousarray(stops, dtype=float)
        (_, plan_real_vr, plan_reals, _), (_, plan_integer_vr, plan_integers, _), plan_booleans_read = self._plan_reads
        _, plan_boolean_vr, plan_booleans, _ = plan_booleans_read
        plan_real_values = np.zeros((count, plan_reals))
        plan_integer_values = np.zeros((count, plan_integers), dtype=np.intc)
        plan_boolean_values = np.zeros((count, plan_booleans), dtype=np.intc)
        width = len(self.output_names)
        samples = np.zeros((count, points, width + 1))
        statuses = np.zeros(count, dtype=np.intc)
        failed_call = np.zeros(count, dtype=np.intc)
        seconds = np.zeros(count)
        batch = _CaseBatch(
            count,
            ctypes.addressof(layout.real_vrs),
            len(layout.reals),
            real_values.ctypes.data,
            ctypes.addressof(layout.integer_vrs),
            len(layout.integers),
            integer_values.ctypes.data,
            stops.ctypes.data,
            times.ctypes.data,
            points,
            ctypes.addressof(plan_real_vr),
            plan_reals,
            plan_real_values.ctypes.data,
            ctypes.addressof(plan_integer_vr),
            plan_integers,
            plan_integer_values.ctypes.data,
            ctypes.addressof(plan_boolean_vr),
            plan_booleans,
            plan_boolean_values.ctypes.data,
            ctypes.addressof(self._output_vrs),
            width,
            samples.ctypes.data,
            statuses.ctypes.data,
            failed_call.ctypes.data,
            seconds.ctypes.data,
            ctypes.addressof(self._batch_case),
        )
        batch_messages: list[list[str]] = [[] for _ in range(count)]
        self._batch_messages = batch_messages
        try:
            ran = _case_batch()(
                ctypes.byref(self._case_functions), self._fmu.component, int(not self._fresh), ctypes.byref(batch)
            )
        finally:
            self._batch_case.value = -1
            self._batch_messages = []
        self._fresh = False
        columns = ["time", *self.output_names]
        results: list[tuple[CaseResult | FMUError, float]] = []
        for i, case in enumerate(cases[:ran]):
            messages = batch_messages[i]
            if statuses[i] >= FMI2_ERROR:
                errors = [m for m in messages if m.startswith(("Error", "Fatal"))]
                call = _BATCH_CALLS[failed_call[i]]
                message = errors[-1].split(": ", 1)[1] if errors else f"{call} returned {_STATUS[statuses[i]]}"
                results.append((FMUError(message), float(seconds[i])))
                continue
            plan = self._plan_outcome(
                case.method,
                plan_real_values[i].tolist(),
                plan_integer_values[i].tolist(),
                plan_boolean_values[i].tolist(),
            )
            result = CaseResult(case=case, plan=plan, columns=columns, samples=samples[i], messages=messages)
            results.append((result, float(seconds[i])))
        if ran:  # as after run(): the last case's (a copy: run clears it)
            self.messages = list(batch_messages[ran - 1])
        return results

    def close(self) -> None:
        if self._fmu is not None:
            self._fmu.freeInstance()
            self._fmu = None
            shutil.rmtree(self._unzip_dir, ignore_errors=True)

    def __enter__(self) -> Manipulator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        with contextlib.suppress(Exception):  # interpreter shutdown may have torn down ctypes
            self.close()


# The plan's Real outputs after its coefficients b1..bn, in _read_plan's order.
_PLAN_REALS = (
    "plan_s",
    "plan_residual",
    "domain_margin",
    "u1_max_abs",
    "u2_max_abs",
    "horizon_min",
    "plan_end_error",
    "plan_min_sin",
    "plan_wheel_travel",
)
_KIND = {"Real": "real", "Integer": "integer", "Enumeration": "integer", "Boolean": "boolean"}
_POINTER = ctypes.c_void_p
# The FMI 2 functions a case calls, after the component: argument types (fmi2Boolean is an int).
_SIGNATURES: dict[str, list[Any]] = {
    "fmi2Reset": [],
    "fmi2SetupExperiment": [ctypes.c_int, fmi2Real, fmi2Real, ctypes.c_int, fmi2Real],
    "fmi2EnterInitializationMode": [],
    "fmi2ExitInitializationMode": [],
    "fmi2Terminate": [],
    "fmi2DoStep": [fmi2Real, fmi2Real, ctypes.c_int],
    "fmi2SetReal": [_POINTER, ctypes.c_size_t, _POINTER],
    "fmi2SetInteger": [_POINTER, ctypes.c_size_t, _POINTER],
    "fmi2GetReal": [_POINTER, ctypes.c_size_t, _POINTER],
    "fmi2GetInteger": [_POINTER, ctypes.c_size_t, _POINTER],
    "fmi2GetBoolean": [_POINTER, ctypes.c_size_t, _POINTER],
}


def _real(name: str, value: Any) -> float:
    """A Real variable's value as a C double: a number (not a bool), within double's range."""
    if isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_)):
        try:
            return float(value)
        except OverflowError:
            pass
    raise FMUError(f"{name} = {value!r} (expected a number)")


def _checked_values(layout: _Layout, values: dict[str, float | int]) -> tuple[list[float], list[int]]:
    """The layout's Real and Integer values, checked: ctypes would wrap an integer out of range
    silently (2**32 + 2 became 2) and turn a bool into a number."""
    for name in layout.integers:
        value = values[name]
        if not (isinstance(value, (int, np.integer)) and not isinstance(value, bool) and -(2**31) <= value < 2**31):
            raise FMUError(f"{name} = {value} (expected a 32-bit integer)")
    given = [values[name] for name in layout.reals]  # plain floats need no check: the usual case
    reals = [v if type(v) is float else _real(n, v) for n, v in zip(layout.reals, given, strict=True)]
    return reals, [int(values[name]) for name in layout.integers]


def _bind(dll: Any, name: str, argtypes: list[Any]) -> Any:
    function = dll[name]  # a function object of our own: fmpy's keep their argument types
    function.argtypes = [fmi2Component, *argtypes]
    function.restype = ctypes.c_int
    return function


@dataclass(frozen=True)
class ClosedLoopRun:
    """What Manipulator.closed_loop returns: per communication point k * step (rows), the motors'
    speed references and actual speeds (2 columns each) and the sampled outputs; the outputs
    read once at the step asked for; the largest voltage of either motor and their summed time
    saturated, s."""

    references: np.ndarray
    actual: np.ndarray
    samples: np.ndarray
    once: np.ndarray
    max_voltage: float
    saturated_time: float


@dataclass(frozen=True)
class _Layout:
    """A set of variables to set in one go: the Reals and the Integers, with value references."""

    reals: tuple[str, ...]
    integers: tuple[str, ...]
    real_vrs: Any
    integer_vrs: Any


@cache
def _enumeration(name: str, path: Path | None = None) -> dict[str, int]:
    """Item values of an enumeration type of the FMU at ``path`` (the default FMU), by item name.

    An explicit path matters: an FMU given by path must not need the default one built.
    """
    for declared in model_description(path).typeDefinitions:
        if declared.name == name:
            return {item.name: int(item.value) for item in declared.items}
    raise KeyError(name)


class MotorModel(ctypes.Structure):
    """nhstudy/native/closed_loop.c's MotorModel: one digital motor loop's matrices and gains."""

    _fields_: ClassVar = [
        ("states", ctypes.c_int),
        ("a", ctypes.c_double * 9),
        ("b", ctypes.c_double * 3),
        ("speed_row", ctypes.c_double * 3),
        ("kp", ctypes.c_double),
        ("ki", ctypes.c_double),
        ("kd", ctypes.c_double),
        ("derivative_tau", ctypes.c_double),
        ("voltage_limit", ctypes.c_double),
        ("period", ctypes.c_double),
        ("substeps", ctypes.c_int),
        ("anti_windup", ctypes.c_int),
        ("composed_substeps", ctypes.c_int),
        ("voltage_rows", ctypes.c_double * (MAX_COMPOSED_SUBSTEPS * MAX_AUGMENTED)),
        ("end", ctypes.c_double * ((MAX_AUGMENTED - 1) * MAX_AUGMENTED)),
        ("composed_bound", ctypes.c_double),
    ]

    @classmethod
    def from_matrices(cls, m: Any, anti_windup: bool = True) -> MotorModel:
        """From a nhstudy.motors.DigitalLoopMatrices."""
        n = m.a.shape[0]
        model = cls()
        model.states = n
        for i in range(n):
            model.b[i] = float(m.b[i])
            model.speed_row[i] = float(m.speed_row[i])
            for j in range(n):
                model.a[i * n + j] = float(m.a[i, j])
        model.kp, model.ki, model.kd = float(m.kp), float(m.ki), float(m.kd)
        model.derivative_tau, model.voltage_limit, model.period = (
            float(m.derivative_tau),
            float(m.voltage_limit),
            float(m.period),
        )
        model.substeps = int(m.substeps)
        model.anti_windup = int(anti_windup)
        composed = composed_step(m)
        if composed is not None:  # row-major, n + 2 columns (the C side pads them as it pads a)
            model.composed_substeps = int(m.substeps)
            for index, value in enumerate(composed.voltage_rows.ravel()):
                model.voltage_rows[index] = float(value)
            for index, value in enumerate(composed.end.ravel()):
                model.end[index] = float(value)
            model.composed_bound = float(composed.bound)
        return model


# nhstudy/native/case_batch.c's CaseFunctions, in its order (and its CALL_ numbers).
_BATCH_CALLS = (
    "fmi2Reset",
    "fmi2SetReal",
    "fmi2SetInteger",
    "fmi2SetupExperiment",
    "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode",
    "fmi2GetReal",
    "fmi2GetInteger",
    "fmi2GetBoolean",
    "fmi2DoStep",
    "fmi2Terminate",
)


class _CaseFunctions(ctypes.Structure):
    _fields_: ClassVar = [(name, ctypes.c_void_p) for name in _BATCH_CALLS]


class _CaseBatch(ctypes.Structure):
    """nhstudy/native/case_batch.c's CaseBatch: addresses of the batch's tables."""

    _fields_: ClassVar = [
        ("count", ctypes.c_size_t),
        ("real_vr", ctypes.c_void_p),
        ("reals", ctypes.c_size_t),
        ("real_values", ctypes.c_void_p),
        ("integer_vr", ctypes.c_void_p),
        ("integers", ctypes.c_size_t),
        ("integer_values", ctypes.c_void_p),
        ("stop_times", ctypes.c_void_p),
        ("times", ctypes.c_void_p),
        ("points", ctypes.c_size_t),
        ("plan_real_vr", ctypes.c_void_p),
        ("plan_reals", ctypes.c_size_t),
        ("plan_real_values", ctypes.c_void_p),
        ("plan_integer_vr", ctypes.c_void_p),
        ("plan_integers", ctypes.c_size_t),
        ("plan_integer_values", ctypes.c_void_p),
        ("plan_boolean_vr", ctypes.c_void_p),
        ("plan_booleans", ctypes.c_size_t),
        ("plan_boolean_values", ctypes.c_void_p),
        ("output_vr", ctypes.c_void_p),
        ("outputs", ctypes.c_size_t),
        ("samples", ctypes.c_void_p),
        ("statuses", ctypes.c_void_p),
        ("failed_call", ctypes.c_void_p),
        ("seconds", ctypes.c_void_p),
        ("cursor", ctypes.c_void_p),
    ]


@cache
def _case_batch() -> Any:
    function = _library().nh_run_case_batch
    function.argtypes = [ctypes.POINTER(_CaseFunctions), ctypes.c_void_p, ctypes.c_int, ctypes.POINTER(_CaseBatch)]
    function.restype = ctypes.c_size_t
    return function


@cache
def _library() -> Any:
    return ctypes.CDLL(str(loop_library_path()))


@cache
def _closed_loop() -> Any:
    function = _library().nh_closed_loop
    pointer = ctypes.c_void_p
    function.argtypes = [
        pointer,
        pointer,
        pointer,
        pointer,
        ctypes.POINTER(MotorModel),
        ctypes.c_double,
        ctypes.c_size_t,
        pointer,
        ctypes.c_int,
        pointer,
        ctypes.c_size_t,
        pointer,
        pointer,
        ctypes.c_size_t,
        pointer,
        ctypes.c_size_t,
        pointer,
        pointer,
        ctypes.POINTER(ctypes.c_size_t),
    ]
    function.restype = ctypes.c_int
    return function


def plan_case(case: Case, output_interval: float = 0.1) -> CaseResult:
    """Plan and simulate one case with a fresh FMU instance (for one-off use; batch: Manipulator)."""
    with Manipulator(joints=case.joints) as manipulator:
        return manipulator.run(case, output_interval=output_interval)


__all__ = ["METHODS", "Manipulator", "plan_case"]
