"""Tables for people: trajectories with angles in degrees, every column named with its unit.

The convention of every CSV nhstudy writes (results.csv and the trajectories alike): angles in
degrees (NAME_deg), speeds in rad/s (NAME_rad_s, as the motors and the FMU have them), times in
seconds (NAME_s), voltages in volts (NAME_V); dimensionless columns carry no suffix.
"""

from __future__ import annotations

import math

import pandas as pd

from nhstudy.fmu import DEFAULT_JOINTS, fmu_path, joints_of, model_description

# The FMU's units (modelDescription.xml) as column suffixes, and the factor to the column's unit.
SUFFIXES = {
    "rad": ("deg", 180.0 / math.pi),
    "rad/s": ("rad_s", 1.0),
    "s": ("s", 1.0),
    "1/s": ("per_s", 1.0),
    "1/s2": ("per_s2", 1.0),
    **{f"1/s{p}": (f"per_s{p}", 1.0) for p in range(3, 10)},  # v2's coefficients b4 .. b9
}


def column_name(name: str, unit: str | None) -> str:
    """NAME with its unit's suffix (NAME itself for a dimensionless quantity)."""
    return f"{name}_{SUFFIXES[unit][0]}" if unit in SUFFIXES else name


def trajectory_in_degrees(trajectory: pd.DataFrame) -> pd.DataFrame:
    """The FMU's outputs over time with each column named by its unit, angles in degrees.

    The units come from modelDescription.xml (of the FMU for as many joints as the trajectory has),
    so a new output is named and converted without code changes.
    """
    joints = joints_of(trajectory.columns)
    description = model_description(fmu_path(joints=joints if joints else DEFAULT_JOINTS))
    units = {v.name: v.unit for v in description.modelVariables}
    renamed = {"time": "time_s"}
    converted = trajectory.copy()
    for column in trajectory.columns:
        unit = units.get(column)
        if unit in SUFFIXES:
            factor = SUFFIXES[unit][1]
            if factor != 1.0:
                converted[column] = trajectory[column] * factor
            renamed[column] = column_name(column, unit)
    return converted.rename(columns=renamed)
