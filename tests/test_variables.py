"""One source of truth: the C enum and table and modelDescription.xml all come from variables.toml."""

from __future__ import annotations

import re

import pytest
from conftest import FMU_SOURCES, builder
from fmpy import read_model_description


def test_packaged_fmu_matches_the_variable_spec(fmu_file):
    spec = builder().load_spec(FMU_SOURCES / "variables.toml")
    md = read_model_description(str(fmu_file))
    declared = {v.name: (v.valueReference, v.causality, v.type) for v in md.modelVariables}
    expected = {v.name: (v.vr, v.causality, v.type) for v in spec.variables}
    assert declared == expected


def test_generated_header_agrees_with_model_description(fmu_file):
    build = builder()
    spec = build.load_spec(FMU_SOURCES / "variables.toml")
    header = build.render_header(spec, "{guid}")
    enum = {name: int(value) for name, value in re.findall(r"VR_(\w+) = (\d+),", header)}
    md = read_model_description(str(fmu_file))
    assert enum == {v.name.upper().replace("(", "_").replace(")", ""): v.valueReference for v in md.modelVariables}
    # The shipped source header is the one generated for this binary's GUID.
    import zipfile

    shipped = zipfile.ZipFile(fmu_file).read("sources/variables.h").decode()
    assert f'#define NH_GUID "{md.guid}"' in shipped
    assert re.findall(r"VR_(\w+) = (\d+),", shipped) == re.findall(r"VR_(\w+) = (\d+),", header)


def test_c_sources_use_no_literal_value_references():
    """The C model names every variable through the generated enum, never by number."""
    for path in FMU_SOURCES.glob("*.c"):
        text = path.read_text()
        assert not re.search(r"(real|integer|boolean)\[\s*\d+\s*\]", text), path.name


def test_joint_count_is_one_constant():
    build = builder()
    header = build.render_header(build.load_spec(FMU_SOURCES / "variables.toml"), "{guid}")
    assert f"#define NH_JOINTS {build.JOINTS}" in header
    variables = build.load_spec(FMU_SOURCES / "variables.toml").variables
    assert len([v for v in variables if re.fullmatch(r"theta\d", v.name)]) == build.JOINTS


def test_missing_compiler_is_a_clear_build_error(monkeypatch):
    build = builder()
    monkeypatch.setenv("PATH", "")
    monkeypatch.setenv("CC", "")
    monkeypatch.setattr(build.sysconfig, "get_config_var", lambda name: None)
    with pytest.raises(build.BuildError, match=r"no C compiler found .* install one"):
        build.find_compiler()
