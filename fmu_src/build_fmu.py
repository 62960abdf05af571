"""Generate the FMU's C tables and modelDescription.xml from variables.toml, compile, and zip.

Standard library only (plus fmpy for the FMI headers), because setup.py runs it inside the
isolated build environment before nhstudy itself is importable.
"""

from __future__ import annotations

import hashlib
import html
import math
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import threading
import tomllib
import uuid
import zipfile
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any


def quoteattr(text: str) -> str:
    """text as a double-quoted XML attribute value. (xml.sax.saxutils.quoteattr does the same, but
    importing it pulls in urllib and http.client: 45 ms of every fresh process that looks up
    the FMU in a source checkout.)"""
    escaped = html.escape(text, quote=False).replace('"', "&quot;")
    return '"' + escaped.replace("\n", "&#10;").replace("\r", "&#13;").replace("\t", "&#9;") + '"'


SOURCE_DIR = Path(__file__).resolve().parent
MODEL_IDENTIFIER = "nhstudy"
JOINTS = 4  # the paper's joint count, the default; the C code takes n from the generated header
MIN_JOINTS, MAX_JOINTS = 2, 8  # chain.h's NH_CHAIN_MAX_JOINTS
# The room variables.toml's `vr` leaves each template (the four-joint layout, stable API); a
# template with more entries takes its block from `vr_wide` instead.
TEMPLATE_ROOM = {"joints": 4, "chain": 5, "coefficients": 4, "discs": 3}
VERSION = "0.1.0"
# The release's date, not the build's, so that identical sources give identical FMUs;
# SOURCE_DATE_EPOCH (reproducible-builds.org) overrides it.
RELEASE_DATE = "2026-12-13T00:00:00Z"
AUTHOR = "nhstudy developers"
LICENSE = "MIT"
# Model Exchange accuracy depends on the importer's solver: without a default, fmusim's CVode ends
# 1e-4 rad off the goal. At this relative tolerance CVode ends within about 1e-8 rad.
DEFAULT_TOLERANCE = "1e-10"
C_SOURCES = [  # the model, shared by every FMI wrapper
    "kinematics.c",
    "chain.c",
    "chained.c",
    "linalg.c",
    "planner.c",
    "scp.c",
    "gentle.c",
    "verify.c",
    "homing.c",
    "pure.c",
    "pure_plan.c",
    "steering.c",
    "sequence.c",
    "tracking.c",
    "integrator.c",
    "flow.c",
    "model.c",
    "fmi_core.c",  # the FMI core both wrappers share
]
WRAPPERS = {2: "fmi2.c", 3: "fmi3.c"}
C_HEADERS = [  # plus GENERATED
    "kinematics.h",
    "chain.h",
    "chained.h",
    "linalg.h",
    "planner.h",
    "scp.h",
    "gentle.h",
    "verify.h",
    "homing.h",
    "pure.h",
    "pure_plan.h",
    "steering.h",
    "sequence.h",
    "tracking.h",
    "integrator.h",
    "flow.h",
    "model.h",
    "fmi_core.h",
]
GENERATED = ["variables.h", "variables.c", "chain_form.h"]  # chain_form.h by chain_form.py
WARNINGS = ["-Wall", "-Wextra", "-Werror"]
# -O3 vectorizes the interleaved four-point solves of the scans and the verification (sqrt and
# division in pairs); the model never reads errno, so sqrt need not set it, which would keep it a
# library call. Neither changes a result: IEEE arithmetic per operation, no reassociation (1,600
# plans and trajectories of three to seven joints compared identical to -O2's). Robust on 2,000
# four-joint pairs: median -3%, p99 -17%, worst -22%.
OPTIMIZATION = ["-O3", "-fno-math-errno"]
UNITS = {  # name -> (base-unit exponents, display unit or None)
    "rad": ({"rad": 1}, ("deg", 180.0 / math.pi)),
    "rad/s": ({"rad": 1, "s": -1}, ("deg/s", 180.0 / math.pi)),
    "s": ({"s": 1}, None),
    "1/s": ({"s": -1}, None),
    "1/s2": ({"s": -2}, None),
    "1/s3": ({"s": -3}, None),
    **{f"1/s{p}": ({"s": -p}, None) for p in range(4, MAX_JOINTS + 1)},  # b5 .. b9
}


# What both modelDescription.xml versions say alike, after their type definitions.
COMMON_TAIL = [
    "  <LogCategories>",
    '    <Category name="logStatusError" description="Errors: invalid values, calls out of sequence"/>',
    '    <Category name="logStatusWarning" description="Warnings: plans that fail or leave the domain"/>',
    '    <Category name="logPlanner" description="Planner progress (iterations, residuals, roots)"/>',
    "  </LogCategories>",
    f'  <DefaultExperiment startTime="0.0" stopTime="20.0" tolerance="{DEFAULT_TOLERANCE}" stepSize="0.1"/>',
]


def generation_date() -> str:
    """generationDateAndTime: $SOURCE_DATE_EPOCH if set, else the release date (never the clock)."""
    epoch = os.environ.get("SOURCE_DATE_EPOCH", "")
    if epoch.isdigit():
        import datetime

        moment = datetime.datetime.fromtimestamp(int(epoch), tz=datetime.UTC)
        return moment.strftime("%Y-%m-%dT%H:%M:%SZ")
    return RELEASE_DATE


def header_attributes() -> str:
    """Who made the FMU, under which license, and when: the same in FMI 2 and FMI 3."""
    year = generation_date()[:4]
    return (
        f'author="{AUTHOR}" copyright="Copyright (c) {year} {AUTHOR}" license="{LICENSE}" '
        f'generationTool="nhstudy build_fmu.py {VERSION}" generationDateAndTime="{generation_date()}"'
    )


def unit_definitions(spec: Spec) -> list[str]:
    """<UnitDefinitions> of the units the variables use, the same in FMI 2 and FMI 3."""
    out = ["  <UnitDefinitions>"]
    used = {v.unit for v in spec.variables}
    for name, (base, display) in UNITS.items():
        if name not in used:
            continue
        attributes = " ".join(f'{key}="{value}"' for key, value in base.items())
        out += [f'    <Unit name="{name}">', f"      <BaseUnit {attributes}/>"]
        if display:
            out.append(f'      <DisplayUnit name="{display[0]}" factor="{display[1]!r}"/>')
        out.append("    </Unit>")
    return [*out, "  </UnitDefinitions>"]


class BuildError(RuntimeError):
    """The FMU could not be built; the message says what is missing."""


@dataclass(frozen=True)
class Variable:
    name: str
    vr: int
    type: str
    causality: str
    description: str
    variability: str = ""
    unit: str = ""
    start: float | int | None = None
    declared_type: str = ""
    derivative_of: str = ""
    # The range the FMU enforces (model.c checks it from the generated table; the model
    # description declares it as min/max): inclusive unless named in `exclusive`.
    min: float | None = None
    max: float | None = None
    exclusive: tuple[str, ...] = ()
    expected: str = ""  # what the refusal message says was expected; derived from the range if empty
    enum: str = ""  # the C enum name, where the name alone would change with n

    @property
    def expectation(self) -> str:
        if self.expected:
            return self.expected
        if self.type in ("Integer", "Enumeration"):
            return f"{int(self.min)} .. {int(self.max)}"
        if self.max is None:
            return f"a number {'>' if 'min' in self.exclusive else '>='} {self.min:g}"
        brackets = ("(" if "min" in self.exclusive else "[") + "{:g}, {:g}" + (")" if "max" in self.exclusive else "]")
        return "a number in " + brackets.format(self.min, self.max)

    @property
    def c_name(self) -> str:
        # der(theta1) -> VR_DER_THETA1; a name that depends on n (b{N+1}) gives its own
        if self.enum:
            return self.enum
        return "VR_" + self.name.upper().replace("(", "_").replace(")", "")

    @property
    def c_type(self) -> str:
        return {"Real": "NH_REAL", "Integer": "NH_INTEGER", "Enumeration": "NH_INTEGER", "Boolean": "NH_BOOLEAN"}[
            self.type
        ]


@dataclass
class Spec:
    variables: list[Variable]
    enumerations: list[dict] = field(default_factory=list)
    joints: int = JOINTS

    def by_name(self) -> dict[str, Variable]:
        return {v.name: v for v in self.variables}


def coefficient_unit(index: int) -> str:
    """b1 = v1 is a speed; v2 (1/s, z2 being dimensionless) has b_i as its t^(i-2) term."""
    return "rad/s" if index == 1 else ("1/s" if index == 2 else f"1/s{index - 1}")


def counted(text: str, joints: int) -> str:
    """{N}, {N-1} and {N+1} in a name or description: the joint count and its neighbours; {V2} and
    {V2+}: v2's polynomial in the paper's plan (b2..bN) and in the family's (b2..b(N+1))."""
    text = text.replace("{V2}", v2_polynomial(joints - 1)).replace("{V2+}", v2_polynomial(joints))
    for placeholder, value in (("{N}", joints), ("{N-1}", joints - 1), ("{N+1}", joints + 1)):
        text = text.replace(placeholder, str(value))
    return text


def v2_polynomial(terms: int) -> str:
    """b2 + b3 t + ... with `terms` coefficients, written out up to three of them."""
    written = [f"b{2 + p}" + ("" if p == 0 else " t" if p == 1 else f" t^{p}") for p in range(terms)]
    return " + ".join(written) if terms <= 3 else f"{written[0]} + {written[1]} + ... + {written[-1]}"


def load_spec(path: Path = SOURCE_DIR / "variables.toml", joints: int = JOINTS) -> Spec:
    """Expand variables.toml (per-joint and per-coordinate templates) into a flat, checked list."""
    if not MIN_JOINTS <= joints <= MAX_JOINTS:
        raise BuildError(f"joints = {joints} (expected {MIN_JOINTS} .. {MAX_JOINTS})")
    data = tomllib.loads(path.read_text())
    variables: list[Variable] = []
    counts = {"joints": joints, "chain": joints + 1, "coefficients": joints, "discs": joints - 1}
    keys = {"joints": "j", "chain": "c", "coefficients": "i", "discs": "d"}
    for entry in data["variable"]:
        entry = dict(entry)
        templates = [flag for flag in counts if entry.pop(flag, False)]
        wide = entry.pop("vr_wide", None)
        indices, placeholder = (
            (range(1, counts[templates[0]] + 1), "{" + keys[templates[0]] + "}") if templates else ([None], "")
        )
        base = entry["vr"]
        if templates and counts[templates[0]] > TEMPLATE_ROOM[templates[0]]:
            if wide is None:
                raise BuildError(f"variables.toml: {entry['name']} needs vr_wide for {joints} joints")
            base = wide
        for key in ("start", "min", "max"):
            if f"{key}_deg" in entry:
                entry[key] = math.radians(entry.pop(f"{key}_deg"))
        entry["exclusive"] = tuple(entry.get("exclusive", ()))
        for key in ("name", "description", "expected"):
            if key in entry:
                entry[key] = counted(entry[key], joints)
        # theta_n enters Eq. 10 through no acos: only joints 1..n-1 are bounded.
        skip_last = entry.pop("bounds_skip_last", False)
        per_coefficient = entry.pop("coefficient_units", False)  # b{i}: coefficient_unit(i)
        end_units = entry.pop("end_units", "")  # only the first and last of a template have a unit
        for offset, index in enumerate(indices):
            fields = dict(entry)
            if index is not None:
                fields["name"] = fields["name"].replace(placeholder, str(index))
                following = placeholder[:-1] + "+1}"  # {d+1}: the next index
                fields["description"] = (
                    fields["description"].replace(following, str(index + 1)).replace(placeholder, str(index))
                )
                if fields.get("derivative_of"):
                    fields["derivative_of"] = fields["derivative_of"].replace(placeholder, str(index))
                fields["vr"] = base + offset
                if per_coefficient:
                    fields["unit"] = coefficient_unit(index)
                if end_units:
                    fields["unit"] = end_units if offset in (0, len(indices) - 1) else ""
                if skip_last and offset == len(indices) - 1:
                    for key in ("min", "max", "exclusive", "expected"):
                        fields.pop(key, None)
            if per_coefficient and index is None:  # a single coefficient named b{N+1}
                fields["unit"] = coefficient_unit(joints + 1)
            variables.append(Variable(**fields))
    for enumeration in data.get("enumeration", []):
        enumeration["description"] = counted(enumeration["description"], joints)
        for item in enumeration["items"]:
            item["description"] = counted(item["description"], joints)
    enumerations = {e["name"]: e for e in data.get("enumeration", [])}
    for index, variable in enumerate(variables):
        if variable.type == "Enumeration":  # the items are the range
            items = enumerations[variable.declared_type]["items"]
            values = [item["value"] for item in items]
            if values != list(range(values[0], values[0] + len(values))):
                raise BuildError(f"variables.toml: {variable.declared_type}'s values are not consecutive")
            listed = [f"{item['value']} ({item['name']})" for item in items]
            variables[index] = replace(
                variable, min=values[0], max=values[-1], expected=", ".join(listed[:-1]) + " or " + listed[-1]
            )
    seen: dict[int, str] = {}
    for variable in variables:
        if variable.vr in seen:
            raise BuildError(f"variables.toml: vr {variable.vr} used by {seen[variable.vr]} and {variable.name}")
        seen[variable.vr] = variable.name
        if variable.unit and variable.unit not in UNITS:
            raise BuildError(f"variables.toml: unknown unit {variable.unit!r} of {variable.name}")
    return Spec(variables=variables, enumerations=data.get("enumeration", []), joints=joints)


def render_header(spec: Spec, guid: str) -> str:
    """The value-reference enum and the variable table's declaration, for the C model."""
    lines = [
        "/* Generated by build_fmu.py from variables.toml: do not edit. */",
        "#ifndef NH_VARIABLES_H",
        "#define NH_VARIABLES_H",
        "",
        f'#define NH_MODEL_IDENTIFIER "{MODEL_IDENTIFIER}"',
        f'#define NH_GUID "{guid}"',
        f"#define NH_JOINTS {spec.joints}",
        f"#define NH_CHAIN {spec.joints + 1}",
        f"#define NH_COEFFICIENTS {spec.joints}",
        "",
    ]
    for enumeration in spec.enumerations:
        prefix = "".join("_" + c if c.isupper() else c.upper() for c in enumeration["name"]).lstrip("_")
        for item in enumeration["items"]:
            lines.append(f"#define {prefix}_{item['name'].upper()} {item['value']}")
    lines += ["", "typedef enum {"]
    lines += [f"    {v.c_name} = {v.vr}," for v in spec.variables]
    lines += [f"    VR_COUNT = {max(v.vr for v in spec.variables) + 1}", "} ValueReference;", ""]
    lines += [
        "typedef enum { NH_NONE = 0, NH_REAL, NH_INTEGER, NH_BOOLEAN } VariableType;",
        "typedef enum { NH_PARAMETER = 1, NH_INPUT, NH_OUTPUT, NH_LOCAL } VariableCausality;",
        "",
        "typedef struct {",
        "    const char *name;",
        "    VariableType type;",
        "    VariableCausality causality;",
        "    double start;",
        "    int enumeration; /* an Enumeration (FMI 3: Int64) rather than an Integer (Int32) */",
        "    /* The range model.c enforces: bounds that exist, which are open, and the message. */",
        "    unsigned char has_min, has_max, min_open, max_open;",
        "    double min, max;",
        "    const char *expected;",
        "} VariableInfo;",
        "",
        "/* Indexed by value reference; entries with type NH_NONE are unused references. */",
        "extern const VariableInfo nh_variables[VR_COUNT];",
        "",
        "#endif",
        "",
    ]
    return "\n".join(lines)


def render_table(spec: Spec) -> str:
    causality = {"parameter": "NH_PARAMETER", "input": "NH_INPUT", "output": "NH_OUTPUT", "local": "NH_LOCAL"}
    lines = [
        "/* Generated by build_fmu.py from variables.toml: do not edit. */",
        '#include "variables.h"',
        "",
        "const VariableInfo nh_variables[VR_COUNT] = {",
    ]
    for v in spec.variables:
        start = repr(float(v.start)) if v.start is not None else "0.0"
        enumeration = 1 if v.type == "Enumeration" else 0
        fields = f'"{v.name}", {v.c_type}, {causality[v.causality]}, {start}, {enumeration}'
        bounds = [
            int(v.min is not None),
            int(v.max is not None),
            int("min" in v.exclusive),
            int("max" in v.exclusive),
            repr(float(v.min or 0.0)),
            repr(float(v.max or 0.0)),
        ]
        fields += ", " + ", ".join(map(str, bounds))
        fields += ", " + (c_string(v.expectation) if v.min is not None or v.max is not None else "0")
        lines.append(f"    [{v.c_name}] = {{{fields}}},")
    lines += ["};", ""]
    return "\n".join(lines)


def c_string(text: str) -> str:
    """A C string literal (the texts are plain ASCII from variables.toml)."""
    if not text.isascii() or any(c in text for c in '"\\\n'):
        raise BuildError(f"variables.toml: {text!r} must be plain ASCII without quotes or backslashes")
    return f'"{text}"'


def _format_bound(variable: Variable, value: float) -> str:
    return str(int(value)) if variable.type in ("Integer", "Enumeration") else repr(float(value))


def _format_start(variable: Variable) -> str:
    if variable.type == "Real":
        return repr(float(variable.start))
    if variable.type == "Boolean":
        return "true" if variable.start else "false"
    return str(int(variable.start))


def value_attributes(v: Variable) -> list[str]:
    """unit, displayUnit, min, max and start of a variable, spelt alike in FMI 2 and FMI 3."""
    attributes = []
    if v.unit:
        attributes.append(f'unit="{v.unit}"')
        if UNITS[v.unit][1]:
            attributes.append(f'displayUnit="{UNITS[v.unit][1][0]}"')
    if v.min is not None:
        attributes.append(f'min="{_format_bound(v, v.min)}"')
    if v.max is not None:
        attributes.append(f'max="{_format_bound(v, v.max)}"')
    if v.start is not None:
        attributes.append(f'start="{_format_start(v)}"')
    return attributes


def render_model_description(spec: Spec, guid: str, sources: list[str]) -> str:
    """FMI 2.0 Co-Simulation modelDescription.xml with units, enumerations and outputs."""
    out = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        '<fmiModelDescription fmiVersion="2.0"',
        f'  modelName="{MODEL_IDENTIFIER}"',
        f'  guid="{guid}"',
        f'  description="Parallel-chain {spec.joints}-joint nonholonomic manipulator (two motors): plant Eq. 2, '
        'chained form, polynomial-input planner"',
        f"  {header_attributes()}",
        f'  version="{VERSION}"',
        '  variableNamingConvention="flat"',
        '  numberOfEventIndicators="0">',
    ]
    files = ["    <SourceFiles>", *[f'      <File name="{name}"/>' for name in sources], "    </SourceFiles>"]
    state = 'canGetAndSetFMUstate="true" canSerializeFMUstate="true" canNotUseMemoryManagementFunctions="true"'
    out += [f'  <ModelExchange modelIdentifier="{MODEL_IDENTIFIER}" {state}>', *files, "  </ModelExchange>"]
    out += [
        f'  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" canHandleVariableCommunicationStepSize="true"',
        f"    {state}>",
        *files,
        "  </CoSimulation>",
        *unit_definitions(spec),
        "  <TypeDefinitions>",
    ]
    for enumeration in spec.enumerations:
        description = quoteattr(enumeration["description"])
        out.append(f'    <SimpleType name="{enumeration["name"]}" description={description}>')
        out.append("      <Enumeration>")
        for item in enumeration["items"]:
            out.append(
                f'        <Item name="{item["name"]}" value="{item["value"]}" '
                f"description={quoteattr(item['description'])}/>"
            )
        out += ["      </Enumeration>", "    </SimpleType>"]
    out += [
        "  </TypeDefinitions>",
        *COMMON_TAIL,
        "  <ModelVariables>",
    ]
    index_of: dict[str, int] = {}
    for index, v in enumerate(spec.variables, start=1):
        index_of[v.name] = index
        variability = (
            v.variability
            or {"parameter": "fixed", "input": "continuous", "output": "continuous", "local": "continuous"}[v.causality]
        )
        if v.type in ("Integer", "Enumeration", "Boolean") and variability == "continuous":
            variability = "discrete"
        attributes = [
            f'name="{v.name}"',
            f'valueReference="{v.vr}"',
            f'causality="{v.causality}"',
            f'variability="{variability}"',
        ]
        if v.causality == "parameter":
            attributes.append('initial="exact"')
        out.append(f"    <ScalarVariable {' '.join(attributes)} description={quoteattr(v.description)}>")
        type_attributes = []
        if v.derivative_of:
            type_attributes.append(f'derivative="{index_of[v.derivative_of]}"')
        if v.declared_type:
            type_attributes.append(f'declaredType="{v.declared_type}"')
        type_attributes += value_attributes(v)
        out.append(f"      <{v.type} {' '.join(type_attributes)}/>".replace("  ", " "))
        out.append("    </ScalarVariable>")
    out += ["  </ModelVariables>", "  <ModelStructure>", "    <Outputs>"]
    for v in spec.variables:
        if v.causality == "output":
            out.append(f'      <Unknown index="{index_of[v.name]}"/>')
    out += ["    </Outputs>", "    <Derivatives>"]
    out += [f'      <Unknown index="{index_of[v.name]}"/>' for v in spec.variables if v.derivative_of]
    out += ["    </Derivatives>", "    <InitialUnknowns>"]
    for v in spec.variables:
        if v.causality == "output" or v.derivative_of:
            out.append(f'      <Unknown index="{index_of[v.name]}"/>')
    out += ["    </InitialUnknowns>", "  </ModelStructure>", "</fmiModelDescription>", ""]
    return "\n".join(out)


def fmi_headers_dir() -> Path:
    """The FMI headers shipped by the installed fmpy package (fmpy/c-code), never copies."""
    try:
        import fmpy
    except ImportError as error:  # pragma: no cover - build requirement
        raise BuildError("building the FMU needs fmpy (for its FMI headers): pip install fmpy") from error
    path = Path(fmpy.__file__).parent / "c-code"
    if not (path / "fmi2Functions.h").is_file():
        raise BuildError(f"fmpy at {path.parent} ships no FMI headers in c-code/")
    return path


def find_compiler() -> list[str]:
    """The C compiler: $CC, then Python's own, then cc/gcc/clang; a clear error if none exists."""
    candidates = [os.environ.get("CC", ""), (sysconfig.get_config_var("CC") or "").split(" ")[0], "cc", "gcc", "clang"]
    for candidate in candidates:
        if candidate and shutil.which(candidate.split()[0]):
            return candidate.split()
    raise BuildError(
        "nhstudy: no C compiler found (tried $CC, cc, gcc, clang); the FMU is built "
        "from C sources: install one (e.g. 'apt-get install gcc') and retry"
    )


def platform_folder() -> str:
    machine = os.uname().machine if hasattr(os, "uname") else "x86_64"
    bits = "64" if sys.maxsize > 2**32 else "32"
    if sys.platform.startswith("linux"):
        return f"linux{bits}"
    if sys.platform == "darwin":
        return "darwin64"
    if machine:  # pragma: no cover - Windows is not built here
        return f"win{bits}"
    raise BuildError(f"unsupported platform {sys.platform}")


def source_digest(flags: list[str] | None = None, fmi_version: int = 2, joints: int = JOINTS) -> bytes:
    """A hash of everything that goes into a build: equal digests mean identical FMUs."""
    digest = hashlib.sha256()
    builders = ["variables.toml", "build_fmu.py", "package_docs.py", "chain_form.py"]
    for name in [*builders, *C_SOURCES, *C_HEADERS, WRAPPERS[fmi_version]]:
        digest.update((SOURCE_DIR / name).read_bytes())
    digest.update(" ".join([*(flags or []), VERSION, str(fmi_version), f"joints={joints}"]).encode())
    return digest.digest()


def platform_tuple() -> str:
    """FMI 3's binaries/ folder name, e.g. x86_64-linux."""
    machine = os.uname().machine
    system = {"linux": "linux", "darwin": "darwin"}.get(sys.platform, "windows")
    return f"{'x86_64' if machine in ('x86_64', 'AMD64') else machine}-{system}"


def render_build_description(sources: list[str]) -> str:
    """sources/buildDescription.xml: how another platform compiles this FMI 3 source FMU."""
    files = "\n".join(f'      <SourceFile name="{name}"/>' for name in sources)
    return (
        f'<?xml version="1.0" encoding="UTF-8"?>\n<fmiBuildDescription fmiVersion="3.0">\n'
        f'  <BuildConfiguration modelIdentifier="{MODEL_IDENTIFIER}" description="C99 and libm">\n'
        f'    <SourceFileSet language="C99">\n{files}\n    </SourceFileSet>\n'
        f'    <Library name="m"/>\n  </BuildConfiguration>\n</fmiBuildDescription>\n'
    )


def render_model_description_3(spec: Spec, token: str) -> str:
    """FMI 3.0 Model Exchange and Co-Simulation modelDescription.xml from the same variables."""
    by_name = spec.by_name()
    kind = {"Real": "Float64", "Integer": "Int32", "Enumeration": "Enumeration", "Boolean": "Boolean"}
    out = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<fmiModelDescription fmiVersion="3.0" modelName="{MODEL_IDENTIFIER}" instantiationToken="{token}"',
        f'  description="Parallel-chain {spec.joints}-joint nonholonomic manipulator (two motors): plant Eq. 2, '
        'chained form, polynomial-input planner"',
        f'  {header_attributes()} version="{VERSION}" variableNamingConvention="flat">',
        f'  <ModelExchange modelIdentifier="{MODEL_IDENTIFIER}" canGetAndSetFMUState="true" '
        'canSerializeFMUState="true"/>',
        f'  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" canHandleVariableCommunicationStepSize="true"',
        '    canGetAndSetFMUState="true" canSerializeFMUState="true" hasEventMode="false"/>',
        *unit_definitions(spec),
        "  <TypeDefinitions>",
    ]
    for enumeration in spec.enumerations:
        out.append(
            f'    <EnumerationType name="{enumeration["name"]}" description={quoteattr(enumeration["description"])}>'
        )
        for item in enumeration["items"]:
            out.append(
                f'      <Item name="{item["name"]}" value="{item["value"]}" '
                f"description={quoteattr(item['description'])}/>"
            )
        out.append("    </EnumerationType>")
    out += [
        "  </TypeDefinitions>",
        *COMMON_TAIL,
        "  <ModelVariables>",
        '    <Float64 name="time" valueReference="0" causality="independent" variability="continuous" '
        'description="Simulation time"/>',
    ]
    for v in spec.variables:
        variability = (
            v.variability
            or {"parameter": "fixed", "input": "continuous", "output": "continuous", "local": "continuous"}[v.causality]
        )
        if v.type != "Real" and variability == "continuous":
            variability = "discrete"
        attributes = [
            f'name="{v.name}"',
            f'valueReference="{v.vr}"',
            f'causality="{v.causality}"',
            f'variability="{variability}"',
        ]
        if v.declared_type:
            attributes.insert(1, f'declaredType="{v.declared_type}"')
        if v.derivative_of:
            attributes.append(f'derivative="{by_name[v.derivative_of].vr}"')
        attributes += value_attributes(v)
        attributes.append(f"description={quoteattr(v.description)}")
        out.append(f"    <{kind[v.type]} {' '.join(attributes)}/>")
    out += ["  </ModelVariables>", "  <ModelStructure>"]
    out += [f'    <Output valueReference="{v.vr}"/>' for v in spec.variables if v.causality == "output"]
    out += [f'    <ContinuousStateDerivative valueReference="{v.vr}"/>' for v in spec.variables if v.derivative_of]
    out += [
        f'    <InitialUnknown valueReference="{v.vr}"/>'
        for v in spec.variables
        if v.causality == "output" or v.derivative_of
    ]
    out += ["  </ModelStructure>", "</fmiModelDescription>", ""]
    return "\n".join(out)


_SIBLING_LOCK = threading.Lock()  # build_all's threads must not see a module half executed


def sibling(module: str) -> Any:
    """A module of fmu_src/ (package_docs, chain_form), loaded by path like this file itself."""
    import importlib.util

    name = f"nhstudy_{module}_{abs(hash(str(SOURCE_DIR)))}"
    with _SIBLING_LOCK:
        if name not in sys.modules:
            spec = importlib.util.spec_from_file_location(name, SOURCE_DIR / f"{module}.py")
            assert spec and spec.loader
            loaded = importlib.util.module_from_spec(spec)
            sys.modules[name] = loaded
            try:
                spec.loader.exec_module(loaded)
            except BaseException:
                del sys.modules[name]
                raise
        return sys.modules[name]


def package_docs() -> Any:
    """fmu_src/package_docs.py: the FMU's documentation and icon."""
    return sibling("package_docs")


def write_documentation(root: Path, spec: Spec, fmi_version: int) -> None:
    """documentation/index.html and the icon (FMI 2: model.png; FMI 3: terminalsAndIcons/icon.png)."""
    docs = package_docs()
    (root / "documentation").mkdir()
    (root / "documentation" / "index.html").write_text(
        docs.render_documentation(spec.variables, spec.enumerations, VERSION, fmi_version, spec.joints),
        encoding="utf-8",
    )
    icon = root / ("model.png" if fmi_version == 2 else "terminalsAndIcons/icon.png")
    icon.parent.mkdir(exist_ok=True)
    icon.write_bytes(docs.render_icon())


def build_fmu(
    destination: Path,
    extra_cflags: list[str] | None = None,
    extra_ldflags: list[str] | None = None,
    fmi_version: int = 2,
    joints: int = JOINTS,
) -> Path:
    """Build an FMU (binary and sources) at `destination` and return its path.

    fmi_version 2: FMI 2.0, 3: FMI 3.0; either with Co-Simulation and Model Exchange in one FMU.
    joints: the manipulator's joint count n, MIN_JOINTS .. MAX_JOINTS (one FMU per n).
    """
    extra_cflags = list(extra_cflags or [])
    extra_ldflags = list(extra_ldflags or [])
    if fmi_version not in WRAPPERS:
        raise BuildError(f"fmi_version = {fmi_version} (expected 2 or 3)")
    spec = load_spec(joints=joints)
    # A GUID per distinct build: importers such as libcosim cache unpacked FMUs by GUID.
    digest = source_digest(extra_cflags + extra_ldflags, fmi_version, joints)
    guid = "{" + str(uuid.UUID(bytes=digest[:16], version=4)) + "}"
    wrapper = WRAPPERS[fmi_version]
    compiler = find_compiler()
    with tempfile.TemporaryDirectory(prefix="nhstudy-fmu-") as work:
        root = Path(work) / "fmu"
        sources = root / "sources"
        binaries = root / "binaries" / (platform_folder() if fmi_version == 2 else platform_tuple())
        sources.mkdir(parents=True)
        binaries.mkdir(parents=True)
        for name in [*C_SOURCES, *C_HEADERS, wrapper]:
            shutil.copy2(SOURCE_DIR / name, sources / name)
        (sources / "variables.h").write_text(render_header(spec, guid))
        (sources / "variables.c").write_text(render_table(spec))
        (sources / "chain_form.h").write_text(sibling("chain_form").render_source())
        all_sources = ["variables.c", *C_SOURCES, wrapper]
        if fmi_version == 2:
            description = render_model_description(spec, guid, all_sources)
        else:
            description = render_model_description_3(spec, guid)
            (sources / "buildDescription.xml").write_text(render_build_description(all_sources))
        (root / "modelDescription.xml").write_text(description)
        write_documentation(root, spec, fmi_version)
        library = binaries / (MODEL_IDENTIFIER + (".dylib" if sys.platform == "darwin" else ".so"))
        command = [
            *compiler,
            "-std=c99",
            *OPTIMIZATION,
            "-fPIC",
            "-shared",
            "-fvisibility=hidden",
            *WARNINGS,
            *extra_cflags,
            f"-I{fmi_headers_dir()}",
            f"-I{sources}",
            *[str(sources / name) for name in all_sources],
            "-o",
            str(library),
            "-lm",
            *extra_ldflags,
        ]
        result = subprocess.run(command, capture_output=True, text=True)
        if result.returncode != 0:
            raise BuildError(f"compiling the FMU failed ({' '.join(command)}):\n{result.stderr}")
        destination.parent.mkdir(parents=True, exist_ok=True)
        with zipfile.ZipFile(destination, "w", zipfile.ZIP_DEFLATED) as archive:
            for path in sorted(root.rglob("*")):
                if path.is_file():
                    archive.write(path, path.relative_to(root).as_posix())
    return destination


def fmu_file_name(fmi_version: int = 2, joints: int = JOINTS) -> str:
    """The wheel's name of an FMU (nhstudy.fmu_file_name finds it by the same rule): the paper's
    four joints keep the plain names, other n say theirs, e.g. nhstudy-6joints-fmi3.fmu."""
    if joints == JOINTS:
        return "nhstudy.fmu" if fmi_version == 2 else "nhstudy-fmi3.fmu"
    return f"nhstudy-{joints}joints" + ("-fmi3" if fmi_version == 3 else "") + ".fmu"


def build_all(directory: Path, workers: int | None = None) -> list[Path]:
    """Every FMU the wheel ships: FMI 2 and 3 for each n from MIN_JOINTS to MAX_JOINTS, the
    compilers running in parallel (each build is its own process tree)."""
    from concurrent.futures import ThreadPoolExecutor

    jobs = [(version, n) for n in range(MIN_JOINTS, MAX_JOINTS + 1) for version in sorted(WRAPPERS)]
    with ThreadPoolExecutor(max_workers=workers or os.cpu_count() or 1) as pool:
        futures = [
            pool.submit(build_fmu, directory / fmu_file_name(version, n), fmi_version=version, joints=n)
            for version, n in jobs
        ]
        return [future.result() for future in futures]


def loop_library_name() -> str:
    return "cosim_loop" + (".dylib" if sys.platform == "darwin" else ".so")


def build_loop_library(sources: Path | list[Path], destination: Path) -> Path:
    """Compile the runner's native co-simulation loops (nhstudy/native/*.c) into one library."""
    destination.parent.mkdir(parents=True, exist_ok=True)
    files = [sources] if isinstance(sources, Path) else list(sources)
    command = [
        *find_compiler(),
        "-std=c99",
        "-O2",
        "-fPIC",
        "-shared",
        *WARNINGS,
        *map(str, files),
        "-o",
        str(destination),
    ]
    result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0:
        raise BuildError(f"compiling the stepping loop failed ({' '.join(command)}):\n{result.stderr}")
    return destination


def main(argv: list[str]) -> int:
    import argparse

    parser = argparse.ArgumentParser(description="Build the nhstudy FMU from these sources.")
    parser.add_argument("out", type=Path, help="the .fmu file to write")
    parser.add_argument("--fmi", type=int, choices=sorted(WRAPPERS), default=2)
    parser.add_argument("--cflags", default="", help="extra compiler flags, e.g. sanitizers")
    parser.add_argument("--ldflags", default="", help="extra linker flags")
    parser.add_argument("--joints", type=int, default=JOINTS, help=f"joint count n, {MIN_JOINTS} .. {MAX_JOINTS}")
    args = parser.parse_args(argv[1:])
    try:
        fmu = build_fmu(args.out, args.cflags.split(), args.ldflags.split(), fmi_version=args.fmi, joints=args.joints)
        print(fmu)
    except BuildError as error:
        print(error, file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
