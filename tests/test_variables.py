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
    enum = {name: int(value) for name, value in re.findall(r"(VR_\w+) = (\d+),", header)}
    md = read_model_description(str(fmu_file))
    c_names = {v.name: v.c_name for v in spec.variables}
    assert enum == {c_names[v.name]: v.valueReference for v in md.modelVariables}
    assert c_names["der(theta1)"] == "VR_DER_THETA1" and c_names["b5"] == "VR_B_FAMILY"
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


@pytest.mark.parametrize("joints", range(2, 9))
def test_joint_count_is_one_constant(joints):
    """Each n sizes every per-joint, per-coordinate and per-coefficient variable; their value
    references stay unique, and the four-joint layout (stable API) is the one variables.toml
    writes down, the others taking wider blocks where four joints' room is too small."""
    build = builder()
    spec = build.load_spec(FMU_SOURCES / "variables.toml", joints=joints)
    header = build.render_header(spec, "{guid}")
    assert f"#define NH_JOINTS {joints}" in header and f"#define NH_CHAIN {joints + 1}" in header
    names = [v.name for v in spec.variables]
    assert len([n for n in names if re.fullmatch(r"theta\d", n)]) == joints
    assert len([n for n in names if re.fullmatch(r"z\d", n)]) == joints + 1
    assert [n for n in names if re.fullmatch(r"b\d", n)] == [f"b{i}" for i in range(1, joints + 2)]
    vrs = [v.vr for v in spec.variables]
    assert len(vrs) == len(set(vrs))
    by_name = {v.name: v for v in spec.variables}
    assert by_name[f"b{joints + 1}"].unit == f"1/s{joints}" and by_name["b2"].unit == "1/s"
    if joints <= 4:  # within the four-joint room: the four-joint numbers (b{n+1} is the family's own)
        four = {v.name: v.vr for v in build.load_spec(FMU_SOURCES / "variables.toml").variables}
        shared = [v for v in spec.variables if v.name in four and v.enum != "VR_B_FAMILY"]
        assert len(shared) > 50 and all(four[v.name] == v.vr for v in shared)


def test_a_joint_count_outside_two_to_eight_is_a_build_error():
    build = builder()
    for joints in (1, 9):
        with pytest.raises(build.BuildError, match=r"joints = \d \(expected 2 \.\. 8\)"):
            build.load_spec(FMU_SOURCES / "variables.toml", joints=joints)


def test_missing_compiler_is_a_clear_build_error(monkeypatch):
    build = builder()
    monkeypatch.setenv("PATH", "")
    monkeypatch.setenv("CC", "")
    monkeypatch.setattr(build.sysconfig, "get_config_var", lambda name: None)
    with pytest.raises(build.BuildError, match=r"no C compiler found .* install one"):
        build.find_compiler()


def test_the_wheel_and_the_package_name_each_fmu_alike():
    """setup.py packs the FMUs under build_fmu's names; nhstudy.fmu looks for them under its own."""
    from nhstudy.fmu import fmu_file_name

    build = builder()
    names = {(version, n): fmu_file_name(version, n) for version in (2, 3) for n in range(2, 9)}
    assert names == {(version, n): build.fmu_file_name(version, n) for version in (2, 3) for n in range(2, 9)}
    assert names[2, 4] == "nhstudy.fmu" and names[3, 6] == "nhstudy-6joints-fmi3.fmu"
    assert len(set(names.values())) == 14
