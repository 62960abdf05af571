"""The FMU package's documentation/index.html and its icon, generated from the variable table.

Standard library only, like build_fmu.py, which loads this file by path and passes its own
variable objects (name, vr, type, causality, unit, start, min, max, description, ...).
"""

from __future__ import annotations

import html
import itertools
import math
import struct
import zlib
from collections.abc import Iterable
from typing import Any

MODEL = """
<h2>The model</h2>
<p>A parallel-chain nonholonomic manipulator with four joints and two motors. Motor 1 turns the
friction wheel (angle <i>phi</i>), motor 2 turns joint 1; each later joint is driven through a
friction disc whose transmission depends on the joint before it (ratio <i>k</i> = r/R):</p>
<pre>phi' = u1,  th1' = u2,  th2' = k cos(th1) u1,  th3' = k cos(th2) u1,  th4' = k cos(th3) u1</pre>
<p>In the chained coordinates z5 = th4, z4 = k cos th3, z3 = -k&sup2; cos th2 sin th3,
z2 = k&sup3; (cos th1 sin th2 sin th3 - cos&sup2; th2 cos th3), z1 = phi the system is a chain of
integrators, z<sub>i+1</sub>' = z<sub>i</sub> v1, z2' = v2, with v1 = u1. The map inverts by three arc
cosines while th1, th2, th3 lie in (0, 180) deg: the domain every plan must keep (the output
<code>domain_margin</code>; the parameter <code>joint_clearance</code> keeps it away from the edges).</p>
<p><b>Erratum.</b> The paper's input transform (its Eq. 5) lost symbols in print; with the printed
bracket the plant misses the goal by hundreds of degrees. Differentiating z2 along the plant gives
(ci = cos th_i, si = sin th_i)</p>
<pre>v2 = k^4 c2 (c1^2 s3 + 3 c1 s2 c3 + c2^2 s3) u1 - k^3 s1 s2 s3 u2,
u2 = (k^4 c2 (c1^2 s3 + 3 c1 s2 c3 + c2^2 s3) v1 - v2) / (k^3 s1 s2 s3),  u1 = v1,</pre>
<p>which the FMU uses. The repository's docs/model.md derives it; its tests check it symbolically.
The paper's k is not printed either: its boundary values give k = 0.5844, the default.</p>
<h2>What happens at initialization</h2>
<p><code>fmi2ExitInitializationMode</code> / <code>fmi3ExitInitializationMode</code> plans the move from
<code>theta*_start</code> to <code>theta*_goal</code> over the horizon <code>T</code> with the method
<code>planner_method</code>, and verifies it by integrating the plant. <b>A failed plan is a result,
not a failed call</b>: the function returns OK, logs the reason with the status Warning (category
<code>logStatusWarning</code>), sets <code>plan_feasible</code> or <code>plan_converged</code> to false, and in
<code>planned</code> mode the plant then holds still. Invalid parameters are refused with an error status
and a message naming the variable, its value and the range expected (the same range as the
variable's min and max below).</p>
"""

USE = """
<h2>Using the FMU as a component</h2>
<ul>
<li><b>Plan and plant in one</b> (<code>input_mode = planned</code>, the default): set the parameters,
step to <code>T</code>, read <code>phi</code>, <code>theta1..4</code> (the plant), <code>u1_command</code>,
<code>u2_command</code> (the motor speeds the plan asks for).</li>
<li><b>With motor models outside the FMU</b> (<code>external</code> or <code>deviation</code>): connect the
motors' actual speeds to <code>u1_external</code>, <code>u2_external</code>; the motor references are
<code>u1_command</code>, <code>u2_command</code>.</li>
<li><b>As the arm's closed-loop controller</b> (<code>tracking</code>): connect the motors' actual speeds to
<code>u1_external</code>, <code>u2_external</code> and the FMU's <code>u1_reference</code>,
<code>u2_reference</code> to the motors' speed references. It follows the planned path indexed by the
measured friction-wheel angle, slows down at the motors' limits (<code>u1_limit</code>,
<code>u2_limit</code>) and sets <code>tracking_done</code> when the goal is reached. With a plant outside the
FMU use <code>tracking_measured</code> and connect the measured angles to <code>phi_measured</code>,
<code>theta1..4_measured</code>.</li>
<li>Importers that cannot set enumerations (e.g. ecos) set <code>planner_method_number</code> and
<code>input_mode_number</code> instead: nonzero values override the enumerations.</li>
<li>Model Exchange: the horizon <code>T</code> is a time event (the planned commands stop there). The
default experiment's tolerance (1e-10) keeps a variable-step solver within about 1e-8 rad of the
plan; Co-Simulation integrates with the FMU's own adaptive Dormand-Prince 8(5,3) method
(<code>integrator_tolerance</code>) on any communication grid, and under the speed inputs, which
the master holds over a step (<code>external</code>, <code>tracking</code>), with a Taylor series
of the plant's flow to the same tolerance.</li>
</ul>
"""

STYLE = """
body { font-family: sans-serif; max-width: 72em; margin: 2em auto; line-height: 1.4; color: #222; }
table { border-collapse: collapse; font-size: 90%; }
th, td { border: 1px solid #ccc; padding: 0.2em 0.5em; vertical-align: top; text-align: left; }
th { background: #eee; } code { background: #f4f4f4; } pre { background: #f4f4f4; padding: 0.5em; }
"""


def _range(variable: Any) -> str:
    if variable.min is None and variable.max is None:
        return ""
    low = "-inf" if variable.min is None else f"{variable.min:.6g}"
    high = "inf" if variable.max is None else f"{variable.max:.6g}"
    left = "(" if "min" in variable.exclusive or variable.min is None else "["
    right = ")" if "max" in variable.exclusive or variable.max is None else "]"
    return f"{left}{low}, {high}{right}"


def _start(variable: Any) -> str:
    if variable.start is None:
        return ""
    if variable.type == "Real":
        text = f"{float(variable.start):.6g}"
        if variable.unit == "rad":
            text += f" ({math.degrees(variable.start):.6g} deg)"
        return text
    return str(variable.start)


def joints_note(joints: int) -> str:
    """What differs in an FMU for other than the paper's four joints."""
    if joints == 4:
        return ""
    return (
        f"<p><b>This FMU is built for {joints} joints</b> on the same two motors: phi' = u1, th1' = u2, "
        f"th(i+1)' = k cos(th i) u1 for i = 1..{joints - 1}. Its chained coordinates are z1 = phi, "
        f"z{joints + 1} = th{joints} and each z_j the derivative of z_(j+1) along phi's flow; the inverse "
        f"takes {joints - 1} arc cosines while th1..th{joints - 1} lie in (0, 180) deg, and the closed form "
        f"is a polynomial of degree {joints - 1} in s = b1 T (the repository's docs/joints.md derives "
        "them). The four-joint formulas below are the paper's case.</p>"
    )


def render_documentation(
    variables: Iterable[Any], enumerations: list[dict], version: str, fmi_version: int, joints: int = 4
) -> str:
    """documentation/index.html: the model, the erratum, the input modes and every variable."""
    rows = []
    for v in variables:
        cells = [v.name, str(v.vr), v.causality, v.declared_type or v.type, v.unit, _range(v), _start(v), v.description]
        rows.append("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in cells) + "</tr>")
    enumeration_html = []
    for enumeration in enumerations:
        items = "".join(
            f"<tr><td>{item['value']}</td><td><code>{html.escape(item['name'])}</code></td>"
            f"<td>{html.escape(item['description'])}</td></tr>"
            for item in enumeration["items"]
        )
        enumeration_html.append(
            f"<h3>{html.escape(enumeration['name'])}</h3><p>{html.escape(enumeration['description'])}"
            f"</p><table><tr><th>value</th><th>name</th><th>meaning</th></tr>{items}</table>"
        )
    header = (
        "<tr><th>name</th><th>vr</th><th>causality</th><th>type</th><th>unit</th><th>range</th><th>start</th>"
        "<th>description</th></tr>"
    )
    return (
        f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>nhstudy FMU {version}</title>'
        f"<style>{STYLE}</style></head><body>\n<h1>nhstudy FMU {version} (FMI {fmi_version}.0)</h1>\n"
        "<p>Co-Simulation and Model Exchange of the parallel-chain nonholonomic manipulator: plant, "
        "chained form, motion planner and path-following controller in one FMU. Angles are in rad "
        "inside the FMU (display unit deg), speeds in rad/s, times in s.</p>"
        f"{joints_note(joints)}{MODEL}<h2>Planner methods and input modes</h2>{''.join(enumeration_html)}{USE}"
        f"<h2>Variables</h2><table>{header}{''.join(rows)}</table></body></html>\n"
    )


# ---- the icon ------------------------------------------------------------------------------------


def _png(width: int, height: int, pixels: list[list[tuple[int, int, int]]]) -> bytes:
    """An 8-bit RGB PNG (signature, IHDR, one IDAT, IEND)."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    raw = b"".join(b"\x00" + bytes(channel for pixel in row for channel in pixel) for row in pixels)
    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b"")


def _distance_to_segment(x: float, y: float, a: tuple[float, float], b: tuple[float, float]) -> float:
    ax, ay = a
    dx, dy = b[0] - ax, b[1] - ay
    t = max(0.0, min(1.0, ((x - ax) * dx + (y - ay) * dy) / (dx * dx + dy * dy)))
    return math.hypot(x - ax - t * dx, y - ay - t * dy)


def render_icon(size: int = 128) -> bytes:
    """The FMU's icon: the friction wheel and a four-link arm with its joints, drawn here."""
    joints = [(0.30, 0.72), (0.48, 0.52), (0.66, 0.58), (0.78, 0.38), (0.88, 0.18)]
    wheel, wheel_radius = (0.22, 0.78), 0.14
    background, ink, accent = (255, 255, 255), (40, 60, 90), (200, 90, 40)
    pixels = []
    for row in range(size):
        line = []
        for column in range(size):
            x, y = (column + 0.5) / size, (row + 0.5) / size
            colour = background
            ring = abs(math.hypot(x - wheel[0], y - wheel[1]) - wheel_radius)
            if ring < 0.025:
                colour = accent
            if any(_distance_to_segment(x, y, a, b) < 0.022 for a, b in itertools.pairwise(joints)):
                colour = ink
            if any(math.hypot(x - jx, y - jy) < 0.045 for jx, jy in joints[:-1]):
                colour = accent
            line.append(colour)
        pixels.append(line)
    return _png(size, size, pixels)
