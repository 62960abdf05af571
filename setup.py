"""Build hook: compile fmu_src/ into the FMU and pack it into the wheel as nhstudy/resources/.

Everything declarative lives in pyproject.toml; this file exists only because setuptools needs
a command class to run the C build as part of `pip install .`.
"""

import importlib.util
import shutil
import sys
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py
from setuptools.dist import Distribution

ROOT = Path(__file__).resolve().parent


def _load_builder():
    spec = importlib.util.spec_from_file_location("nhstudy_build_fmu", ROOT / "fmu_src" / "build_fmu.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up here
    spec.loader.exec_module(module)
    return module


class BuildWithFMU(build_py):
    """build_py that also compiles the FMU, so no manual step is ever needed."""

    def run(self):
        super().run()
        builder = _load_builder()
        resources = Path(self.build_lib) / "nhstudy" / "resources"
        resources.mkdir(parents=True, exist_ok=True)
        loop = resources / builder.loop_library_name()
        studies = resources / "studies"  # the shipped studies, for 'nhstudy studies' and 'nhstudy run NAME'
        studies.mkdir(parents=True, exist_ok=True)
        for study in sorted((ROOT / "studies").glob("*.toml")):
            shutil.copyfile(study, studies / study.name)
        try:
            built = builder.build_all(resources)  # FMI 2 and 3 for 2 to 8 joints
            builder.build_loop_library(sorted((ROOT / "nhstudy" / "native").glob("*.c")), loop)
        except builder.BuildError as error:
            sys.exit(f"error: {error}")
        print(f"nhstudy: built {len(built)} FMUs ({', '.join(path.name for path in built)}) and {loop}")


class BinaryDistribution(Distribution):
    """The wheel carries a compiled shared library inside the FMU: mark it platform-specific."""

    def has_ext_modules(self):
        return True


setup(cmdclass={"build_py": BuildWithFMU}, distclass=BinaryDistribution)
