"""Where the FMU is: the one packed into the installed package, or one built from a checkout."""

from __future__ import annotations

import hashlib
import importlib.util
import os
import shutil
import sys
from collections.abc import Iterable
from functools import cache
from pathlib import Path
from types import ModuleType

from fmpy import read_model_description
from fmpy.model_description import ModelDescription

from nhstudy.errors import UsageError

PACKAGED_FMU = Path(__file__).resolve().parent / "resources" / "nhstudy.fmu"
FMU_NAMES = {2: "nhstudy.fmu", 3: "nhstudy-fmi3.fmu"}  # FMI 2 (CS and ME), FMI 3 (CS), four joints
DEFAULT_JOINTS, MIN_JOINTS, MAX_JOINTS = 4, 2, 8


def fmu_file_name(fmi_version: int = 2, joints: int = DEFAULT_JOINTS) -> str:
    """The packaged FMU's file name: the paper's four joints keep the plain names, e.g.
    nhstudy.fmu; other joint counts say theirs, e.g. nhstudy-6joints-fmi3.fmu. (fmu_src/build_fmu.py
    names them alike for the wheel; a test holds the two together.)"""
    if joints == DEFAULT_JOINTS:
        return FMU_NAMES[fmi_version]
    return f"nhstudy-{joints}joints" + ("-fmi3" if fmi_version == 3 else "") + ".fmu"


SOURCE_DIR = Path(__file__).resolve().parent.parent / "fmu_src"


def load_builder(source_dir: Path = SOURCE_DIR) -> ModuleType:
    """build_fmu.py of a source checkout (it is not part of the installed package)."""
    name = f"nhstudy_build_fmu_{abs(hash(str(source_dir)))}"
    if name in sys.modules:
        return sys.modules[name]
    path = source_dir / "build_fmu.py"
    if not path.is_file():
        raise UsageError(f"no FMU sources at {source_dir}: building the FMU needs a source checkout")
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses look their module up here while it executes
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise
    return module


@cache
def fmu_path(fmi_version: int = 2, joints: int = DEFAULT_JOINTS) -> Path:
    """The FMU to run: for four joints $NHSTUDY_FMU (FMI 2) or $NHSTUDY_FMU3; for any n the one
    named fmu_file_name(fmi_version, n) in $NHSTUDY_FMU_DIR; else the packaged one, else one
    built from the checkout; the last keeps `pytest` in a plain checkout working without an
    install. joints: the manipulator's n (one FMU per n)."""
    if fmi_version not in FMU_NAMES:
        raise UsageError(f"fmi version {fmi_version} (expected 2 or 3)")
    if not MIN_JOINTS <= joints <= MAX_JOINTS:
        raise UsageError(f"joints = {joints} (expected {MIN_JOINTS} to {MAX_JOINTS})")
    variable = "NHSTUDY_FMU" if fmi_version == 2 else "NHSTUDY_FMU3"
    override = os.environ.get(variable) if joints == DEFAULT_JOINTS else None
    if override:
        path = Path(override)
        if not path.is_file():
            raise UsageError(f"{variable}={override} is not a file")
        return path
    directory = os.environ.get("NHSTUDY_FMU_DIR")
    if directory:
        path = Path(directory) / fmu_file_name(fmi_version, joints)
        if not path.is_file():
            raise UsageError(f"NHSTUDY_FMU_DIR={directory} has no {path.name}")
        return path
    packaged = PACKAGED_FMU.parent / fmu_file_name(fmi_version, joints)
    if packaged.is_file():
        return packaged
    if (SOURCE_DIR / "build_fmu.py").is_file():
        builder = load_builder()
        digest = builder.source_digest(fmi_version=fmi_version, joints=joints).hex()[:16]
        target = _cache_dir() / f"nhstudy-fmi{fmi_version}-{joints}j-{digest}.fmu"
        if not target.is_file():
            # Concurrent builders (parallel test workers) each write their own file, then rename.
            partial = target.with_name(f"{target.name}.{os.getpid()}.partial")
            builder.build_fmu(partial, fmi_version=fmi_version, joints=joints)
            partial.replace(target)
        return target
    raise UsageError("the nhstudy FMU is missing: reinstall with 'pip install nhstudy'")


@cache
def loop_library_path() -> Path:
    """The runner's native stepping loop: packaged, else compiled from the checkout once."""
    sources = sorted((Path(__file__).resolve().parent / "native").glob("*.c"))
    packaged = PACKAGED_FMU.parent / ("cosim_loop" + (".dylib" if sys.platform == "darwin" else ".so"))
    if packaged.is_file():
        return packaged
    if not (SOURCE_DIR / "build_fmu.py").is_file() or not sources:
        raise UsageError("the nhstudy stepping loop library is missing: reinstall nhstudy")
    builder = load_builder()
    digest = hashlib.sha256(b"".join(source.read_bytes() for source in sources)).hexdigest()[:16]
    target = _cache_dir() / f"cosim_loop-{digest}-{builder.loop_library_name()}"
    if not target.is_file():
        builder.build_loop_library(sources, target)
    return target


def _cache_dir() -> Path:
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "nhstudy"


@cache
def model_description(path: Path | None = None) -> ModelDescription:
    """The FMU's modelDescription.xml, parsed once per process."""
    return read_model_description(str(path or fmu_path()))


def joints_of(names: Iterable[str], suffix: str = "") -> int:
    """How many joints a set of names has: theta1..thetan, each followed by `suffix` (e.g.
    "_start" in a model description, "_deg" in a trajectory in degrees)."""
    present = set(names)
    n = 0
    while f"theta{n + 1}{suffix}" in present:
        n += 1
    return n


def joint_count(description: ModelDescription) -> int:
    """The joint count n an FMU was built for: its parameters theta1_start .. thetan_start."""
    return joints_of((v.name for v in description.modelVariables), "_start")


def export_fmu(out_dir: Path, fmi_version: int = 2, joints: int = DEFAULT_JOINTS) -> Path:
    """Copy an FMU (binary and sources) into out_dir for use in other tools."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    target = out_dir / fmu_file_name(fmi_version, joints)
    shutil.copyfile(fmu_path(fmi_version, joints), target)
    return target
