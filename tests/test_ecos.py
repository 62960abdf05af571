"""The FMUs in ecos (the co-simulation engine of the Ecos platform), stock, through its Python
package ecospy: FMI 2 and FMI 3 Co-Simulation on both experiments against fmpy, and the planner
chosen through the Integer stand-in (ecos skips enumerations)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy import simulate_fmu

from nhstudy.fmu import fmu_path

try:
    from ecospy import EcosLib, EcosSimulation, EcosSimulationStructure
except ImportError as error:  # not installed
    pytest.skip(f"ecos not available: {error} (pip install ecospy)", allow_module_level=True)
except OSError as error:  # installed, but Debian's libtbb12 is missing: .ci/run installs it
    pytest.skip(f"ecos cannot load: {error} (apt-get install libtbb12)", allow_module_level=True)

EXPERIMENTS = {1: (5.0, 15.0), 2: (20.0, 10.0)}
PLANT = ["phi", "theta1", "theta2", "theta3", "theta4"]
STEP, STEPS = 0.1, 200


def parameters(experiment: int, **more: float | int) -> dict[str, float | int]:
    start, goal = EXPERIMENTS[experiment]
    return {
        **{f"theta{j}_start": math.radians(start) for j in range(1, 5)},
        **{f"theta{j}_goal": math.radians(goal) for j in range(1, 5)},
        **more,
    }


def run_in_ecos(version: int, values: dict[str, float | int]) -> dict[str, float]:
    """One instance, the values set before initialization (floats as Real, ints as Integer),
    STEPS fixed steps (ecos' step_until stops a step early through its summed clock)."""
    EcosLib.set_log_level("warn")
    with EcosSimulationStructure() as structure:
        structure.add_model("nh", str(fmu_path(version)))
        structure.add_parameter_set("case", {f"nh::{name}": value for name, value in values.items()})
        with EcosSimulation(structure=structure, step_size=STEP) as simulation:
            assert simulation.init(start_time=0.0, parameter_set="case")
            simulation.step(STEPS)
            final = {name: simulation.get_real(f"nh::{name}") for name in PLANT}
            final["plan_iterations"] = simulation.get_integer("nh::plan_iterations")
            final["feasible"] = simulation.get_bool("nh::plan_feasible")
            simulation.terminate()
    return final


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("experiment", [1, 2])
def test_ecos_reproduces_fmpy(version, experiment):
    values = parameters(experiment)
    final = run_in_ecos(version, values)
    reference = simulate_fmu(
        str(fmu_path(version)), stop_time=20.0, output_interval=STEP, output=PLANT, start_values=values
    )
    assert final["feasible"]
    for name in PLANT:
        assert abs(final[name] - reference[name][-1]) < 1e-12, name
    goal = math.radians(EXPERIMENTS[experiment][1])
    assert np.max(np.abs([final[f"theta{j}"] - goal for j in range(1, 5)])) < 1e-8


@pytest.mark.parametrize("version", [2, 3])
def test_ecos_chooses_the_planner_through_the_integer_stand_in(version):
    """planner_method is an enumeration, which ecos cannot set; planner_method_number = 2 (exact)
    takes effect: no Newton iterations (the default, newton, takes several: the negative control)."""
    newton = run_in_ecos(version, parameters(1))
    exact = run_in_ecos(version, parameters(1, planner_method_number=2))
    assert newton["plan_iterations"] > 0 and exact["plan_iterations"] == 0
    assert abs(exact["theta1"] - math.radians(15.0)) < 1e-8
