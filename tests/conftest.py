"""Shared fixtures: one FMU instance for the session, and the paper's experiments."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from nhstudy import Case, Manipulator
from nhstudy.fmu import fmu_path, load_builder

REPO = Path(__file__).resolve().parent.parent
FMU_SOURCES = REPO / "fmu_src"


def builder():
    """The repository's fmu_src/build_fmu.py (tests run from a checkout; the package has no sources)."""
    return load_builder(FMU_SOURCES)


@pytest.fixture(scope="session")
def fmu_file():
    return fmu_path()


@pytest.fixture(scope="session")
def manipulator():
    with Manipulator() as instance:
        yield instance


def experiment(number: int, **settings) -> Case:
    """The paper's Experiment 1 (5 -> 15 deg) or 2 (20 -> 10 deg), T = 20 s, k = 0.5844, e < 1e-6.

    At the paper's tolerance the plant ends up to 7e-6 rad from the goal, so the plant check is
    loosened to 1e-3 deg unless a test says otherwise.
    """
    start, goal = {1: (5.0, 15.0), 2: (20.0, 10.0)}[number]
    settings = {"tolerance": 1e-6, "end_error_limit": math.radians(1e-3), **settings}
    return Case.from_degrees([start] * 4, [goal] * 4, **settings)


def max_error_deg(result) -> float:
    return float(np.max(np.abs(np.degrees(result.error))))


RAD = math.pi / 180.0
