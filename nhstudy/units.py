"""Tables for people: trajectories with angles in degrees, columns named with their units."""

from __future__ import annotations

import math

import pandas as pd

from nhstudy.fmu import model_description


def trajectory_in_degrees(trajectory: pd.DataFrame) -> pd.DataFrame:
    """Angle columns (unit rad in the FMU) to degrees as NAME_deg, speeds (rad/s) as NAME_deg_s.

    The units come from modelDescription.xml, so a new output is converted without code changes.
    """
    units = {v.name: v.unit for v in model_description().modelVariables}
    renamed = {"time": "time_s"}
    converted = trajectory.copy()
    for column in trajectory.columns:
        unit = units.get(column)
        if unit == "rad":
            converted[column] = trajectory[column] * (180.0 / math.pi)
            renamed[column] = f"{column}_deg"
        elif unit == "rad/s":
            converted[column] = trajectory[column] * (180.0 / math.pi)
            renamed[column] = f"{column}_deg_s"
    return converted.rename(columns=renamed)
