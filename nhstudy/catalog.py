"""The shipped studies: packed into the wheel (nhstudy/resources/studies), or the checkout's studies/.

`nhstudy studies` lists them, `nhstudy run NAME` runs one by name, `nhstudy studies copy NAME`
writes one out to edit.
"""

from __future__ import annotations

import shutil
import tomllib
from dataclasses import dataclass
from pathlib import Path

from nhstudy.errors import UsageError

PACKAGED = Path(__file__).resolve().parent / "resources" / "studies"
CHECKOUT = Path(__file__).resolve().parent.parent / "studies"


def studies_dir() -> Path:
    """Where the shipped studies are: the installed package's copy, else the checkout's."""
    if PACKAGED.is_dir():
        return PACKAGED
    if CHECKOUT.is_dir():
        return CHECKOUT
    raise UsageError("the shipped studies are missing: reinstall with 'pip install nhstudy'")


@dataclass(frozen=True)
class ShippedStudy:
    name: str
    path: Path
    description: str


def shipped() -> list[ShippedStudy]:
    """The shipped studies, by name, with the description each file gives itself."""
    found = []
    for path in sorted(studies_dir().glob("*.toml")):
        try:
            table = tomllib.loads(path.read_text()).get("study", {})
        except (OSError, tomllib.TOMLDecodeError):
            table = {}
        description = table.get("description", "") if isinstance(table, dict) else ""
        found.append(ShippedStudy(path.stem, path, " ".join(str(description).split())))
    return found


def resolve(argument: str | Path) -> Path:
    """A study file: the path given if it exists, else the shipped study of that name."""
    path = Path(argument)
    if path.exists():
        return path
    names = {study.name: study.path for study in shipped()}
    name = path.name.removesuffix(".toml")
    if str(argument) == name and name in names:  # a bare name, not a path that is missing
        return names[name]
    choices = ", ".join(sorted(names))
    raise UsageError(
        f"STUDY {argument}: no such file, and no shipped study of that name (shipped: {choices}; "
        "'nhstudy studies' describes them)"
    )


def copy_study(name: str, destination: Path) -> Path:
    """Write the shipped study NAME to destination (a folder or a .toml path); refuses to overwrite."""
    names = {study.name: study.path for study in shipped()}
    if name not in names:
        raise UsageError(f"NAME {name}: no shipped study of that name (shipped: {', '.join(sorted(names))})")
    target = destination / f"{name}.toml" if destination.is_dir() or not destination.suffix else destination
    if target.exists():
        raise UsageError(f"{target} exists: choose another --to, or remove it first")
    target.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(names[name], target)
    return target
