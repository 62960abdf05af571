"""Pieces of the FMU's C model compiled alone for the tests, through ctypes."""

from __future__ import annotations

import ctypes
import functools
import importlib.util
import subprocess
import sys
from pathlib import Path

SOURCE_DIR = Path(__file__).resolve().parent.parent / "fmu_src"
MAX_JOINTS = 8


def compile_library(sources: list[str], work: Path, name: str) -> ctypes.CDLL:
    """fmu_src/<sources> as a shared library in `work`, with chain_form.h generated there."""
    generator = [sys.executable, str(SOURCE_DIR / "chain_form.py")]
    header = subprocess.run(generator, check=True, capture_output=True, text=True).stdout
    (work / "chain_form.h").write_text(header)
    library = work / f"{name}.so"
    command = [
        "cc",
        "-std=c99",
        "-O2",
        "-fPIC",
        "-shared",
        "-Wall",
        "-Wextra",
        "-Werror",
        f"-I{work}",
        f"-I{SOURCE_DIR}",
        *[str(SOURCE_DIR / source) for source in sources],
        "-o",
        str(library),
        "-lm",
    ]
    subprocess.run(command, check=True, capture_output=True)
    return ctypes.CDLL(str(library))


@functools.cache
def homing_library():
    """fmu_src/homing_library.py: homing.c and pure.c alone, with their ctypes types."""
    spec = importlib.util.spec_from_file_location("homing_library", SOURCE_DIR / "homing_library.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


class ChainModel(ctypes.Structure):
    _fields_ = [("n", ctypes.c_int), ("k", ctypes.c_double * (MAX_JOINTS - 1))]


def chain_model(ks: list[float]) -> ChainModel:
    model = ChainModel()
    model.n = len(ks) + 1
    for i, k in enumerate(ks):
        model.k[i] = k
    return model


def doubles(values) -> ctypes.Array:
    return (ctypes.c_double * len(values))(*values)
