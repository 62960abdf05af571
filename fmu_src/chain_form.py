"""Straight-line C for the chained form of 2 to 8 joints, generated from one recursion.

The recursion is the one docs/model.md derives: along the flow of the u1 field (u1 = 1,
u2 = 0) the joint series follow theta_{i+1}' = k_i cos theta_i, and z_j is (n+1-j)! times the
Taylor coefficient of order n+1-j of theta_n. The series of a cosine follows from C' = -S x',
S' = C x'. From z, the cosines come one joint at a time, last first: the coordinate z_{j+2}
reaches back to theta_{j+1} only through theta_{j+2}[1] = k_j cos theta_{j+1}, which enters each
new coefficient linearly, so every new coefficient is carried as value + slope * cosine and the
cosine is one division. The input transform takes one order more (a = L_f1 z2) and the slope of
z2 in cos theta1 (e = dz2/dtheta1).

Run for a fixed n the recursion is a fixed sequence of arithmetic. This module runs it on symbols
instead of numbers and writes that sequence out as C: products with zero vanish, ones drop out,
shared subexpressions are computed once, and only what an output needs is written. The C
compiler sees no loops and no arrays, which is what makes the chained form as cheap at n = 4 as
the paper's closed formulas. Nothing here is specific to one n: the same code writes every n.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

MIN_JOINTS = 2
MAX_JOINTS = 8

Value = float | str  # a constant, or the C name of a computed value
_NAME = re.compile(r"\bt\d+\b")


@dataclass
class Emitter:
    """Hash-consed C expressions: each distinct expression gets one name."""

    text: dict[str, str] = field(default_factory=dict)  # name -> expression
    by_text: dict[str, str] = field(default_factory=dict)

    def define(self, expression: str) -> str:
        if expression in self.by_text:
            return self.by_text[expression]
        name = f"t{len(self.text)}"
        self.text[name] = expression
        self.by_text[expression] = name
        return name

    def mul(self, a: Value, b: Value) -> Value:
        if isinstance(a, float) and isinstance(b, float):
            return a * b
        if a == 0.0 or b == 0.0:
            return 0.0
        if a == 1.0:
            return b
        if b == 1.0:
            return a
        x, y = sorted([c_text(a), c_text(b)])
        return self.define(f"{x} * {y}")

    def add(self, a: Value, b: Value) -> Value:
        if isinstance(a, float) and isinstance(b, float):
            return a + b
        if a == 0.0:
            return b
        if b == 0.0:
            return a
        x, y = sorted([c_text(a), c_text(b)])
        return self.define(f"{x} + {y}")

    def sub(self, a: Value, b: Value) -> Value:
        if isinstance(b, float):
            return self.add(a, -b)
        if a == 0.0:
            return self.define(f"-{b}")
        return self.define(f"{c_text(a)} - {b}")

    def emit(self, outputs: list[Value], done: set[str]) -> list[str]:
        """Declarations of every name the outputs need, in order of definition, except `done`."""
        needed: set[str] = set()
        stack = [o for o in outputs if isinstance(o, str)]
        while stack:
            name = stack.pop()
            if name in needed or name in done or name not in self.text:
                continue
            needed.add(name)
            stack.extend(_NAME.findall(self.text[name]))
        order = sorted(needed, key=lambda name: int(name[1:]))
        done.update(order)
        return [f"    const double {name} = {self.text[name]};" for name in order]


def c_text(value: Value) -> str:
    if isinstance(value, float):
        text = repr(value)
        return f"({text})" if value < 0 else text
    return value


@dataclass
class Affine:
    value: Value
    slope: Value  # value + slope * x in a step's unknown cosine x


def chain_steps(em: Emitter, n: int, solve) -> tuple[list[Value], list[Value], Value, Value]:
    """Run the recursion from the last joint to the first.

    solve(j, order, end) receives the coefficient theta_n[order] = end.value + end.slope * x of
    the unknown cosine x of joint j (0-based) and returns (cosine, sine) of that joint. Returns
    the cosines, the sines, a = L_f1 z2 and e = dz2/dtheta1.
    """
    k = [f"k[{i}]" for i in range(n - 1)]
    theta: list[dict[int, Value]] = [{} for _ in range(n)]
    cosine: list[dict[int, Value]] = [{} for _ in range(n)]
    sine: list[dict[int, Value]] = [{} for _ in range(n)]

    def extend(unknown: int, first: Affine) -> dict[int, tuple[Affine, Affine | None, Affine | None]]:
        fresh: dict[int, tuple[Affine, Affine | None, Affine | None]] = {}
        t = first
        for i in range(unknown + 1, n):
            m = i - unknown
            if i == n - 1:
                fresh[i] = (t, None, None)
                break
            c_sum: Value = 0.0
            s_sum: Value = 0.0
            for p in range(1, m):
                c_sum = em.sub(c_sum, em.mul(float(p), em.mul(theta[i][p], sine[i][m - p])))
                s_sum = em.add(s_sum, em.mul(float(p), em.mul(theta[i][p], cosine[i][m - p])))
            c0, s0 = cosine[i][0], sine[i][0]
            cos_new = Affine(em.sub(em.mul(c_sum, 1.0 / m), em.mul(t.value, s0)), em.sub(0.0, em.mul(t.slope, s0)))
            sin_new = Affine(em.add(em.mul(s_sum, 1.0 / m), em.mul(t.value, c0)), em.mul(t.slope, c0))
            fresh[i] = (t, cos_new, sin_new)
            scale = em.mul(k[i], 1.0 / (m + 1))
            t = Affine(em.mul(scale, cos_new.value), em.mul(scale, cos_new.slope))
        return fresh

    def fix(unknown: int, fresh, x: Value) -> None:
        for i, (t, c, s) in fresh.items():
            m = i - unknown
            theta[i][m] = em.add(t.value, em.mul(t.slope, x))
            if c is not None and s is not None:
                cosine[i][m] = em.add(c.value, em.mul(c.slope, x))
                sine[i][m] = em.add(s.value, em.mul(s.slope, x))

    slope_z2: Value = 0.0
    for j in range(n - 2, -1, -1):
        order = n - 1 - j
        fresh = extend(j, Affine(0.0, k[j]))  # theta_{j+1}[1] = k_j cos theta_j
        end = fresh[n - 1][0]
        c, s = solve(j, order, end)
        fix(j, fresh, c)
        cosine[j][0], sine[j][0] = c, s
        slope_z2 = end.slope
    fresh = extend(-1, Affine(0.0, 0.0))  # theta1 is constant along f1
    z2_scale = float(math.factorial(n - 1))
    a = em.mul(z2_scale * n, fresh[n - 1][0].value)
    e = em.sub(0.0, em.mul(z2_scale, em.mul(slope_z2, sine[0][0])))
    return [cosine[j][0] for j in range(n - 1)], [sine[j][0] for j in range(n - 1)], a, e


@dataclass
class PointSolve:
    """The point solve run on symbols: its emitter and the values the C functions write."""

    em: Emitter
    cosines: list[Value]  # unclamped, of theta1..theta_{n-1}
    sines: list[Value]
    worst: Value  # the largest squared cosine
    undefined: Value  # nonzero where a cosine is undefined
    a: Value
    e: Value


def point_solve(n: int, z: str) -> PointSolve:
    """The point solve from the coordinates z (a format for the C text of coordinate c)."""
    em = Emitter()
    worst: list[Value] = [0.0]
    undefined: list[Value] = [0.0]
    raws: dict[int, Value] = {}

    def solve(j: int, order: int, end: Affine) -> tuple[Value, Value]:
        slope = c_text(end.slope)
        zterm = c_text(em.mul(z.format(c=j + 1), 1.0 / math.factorial(order)))
        offset = zterm if end.value == 0.0 else f"({zterm} - {c_text(end.value)})"
        raw = em.define(f"{slope} != 0.0 ? {offset} / {slope} : 1.0")
        raws[j] = raw
        flag = em.define(f"{slope} == 0.0 ? 1.0 : {c_text(undefined[0])}")
        undefined[0] = flag
        square = em.mul(raw, raw)
        worst[0] = em.define(f"{square} > {c_text(worst[0])} ? {square} : {c_text(worst[0])}")
        x = em.define(f"{raw} > 1.0 ? 1.0 : ({raw} < -1.0 ? -1.0 : {raw})")
        return x, em.define(f"sqrt(1.0 - {x} * {x})")

    _, sines, a, e = chain_steps(em, n, solve)
    cosines = [raws[j] for j in range(n - 1)]  # unclamped: the recursion went on clamped
    return PointSolve(em, cosines, sines, worst[0], undefined[0], a, e)


def point_body(n: int, z: str, out: str) -> tuple[list[str], list[str]]:
    """The statements of the point solve: (base, transform).

    z and out are formats for the C text of input coordinate c and of output `name` of joint j
    (j empty for a scalar). base sets every cosine, every sine but theta1's and `worst`; transform (only inside
    the domain) sets theta1's sine, a and e.
    """
    solved = point_solve(n, z)
    em, cosines, sines = solved.em, solved.cosines, solved.sines
    done: set[str] = set()
    base = em.emit([*cosines, *sines[1:], solved.worst, solved.undefined], done)
    base += [f"    {out.format(name='cosine', j=j)} = {c_text(c)};" for j, c in enumerate(cosines)]
    base += [f"    {out.format(name='sine', j=j)} = {c_text(s)};" for j, s in enumerate(sines) if j > 0]
    base.append(
        f"    {out.format(name='worst', j='')} = {c_text(solved.undefined)} != 0.0 ? NH_CHAIN_UNDEFINED"
        f" : {c_text(solved.worst)};"
    )
    transform = em.emit([sines[0], solved.a, solved.e], done)
    transform += [
        f"    {out.format(name='sine', j=0)} = {c_text(sines[0])};",
        f"    {out.format(name='a', j='')} = {c_text(solved.a)};",
        f"    {out.format(name='e', j='')} = {c_text(solved.e)};",
    ]
    return base, transform


SCAN_WIDTH = 4  # chain.h's NH_CHAIN_SCAN_WIDTH


def scan_function(n: int) -> str:
    """nh_chain<n>_scan: the worst squared cosine and u2 (0 outside) of SCAN_WIDTH points at once.

    The scalar solve is a chain of dependent divisions and square roots, so one point at a time
    waits on their latency. Here each statement is written once per point, the points
    interleaved, and the processor overlaps their chains. Each point's arithmetic is the scalar
    solve's, operation for operation, so the results are the same to the bit. The transform is
    computed for every point and used only inside the domain.
    """
    solved = point_solve(n, "Z[{c}]")
    em = solved.em
    inside_value = f"{c_text(solved.undefined)} != 0.0 ? NH_CHAIN_UNDEFINED : {c_text(solved.worst)}"
    statements = em.emit([solved.worst, solved.undefined, solved.a, solved.e], set())
    lines = [
        f"static void nh_chain{n}_scan(const double *k, const double *z, int stride, const double *v1,",
        "                            const double *v2, double *worst, double *u2) {",
    ]
    lanes = range(SCAN_WIDTH)
    lines += [f"    const double *z_{p} = z + {p} * stride;" for p in lanes]

    def lane(text: str, p: int) -> str:
        return _NAME.sub(lambda m: f"{m.group(0)}_{p}", text).replace("Z[", f"z_{p}[")

    for statement in statements:
        lines += [lane(statement, p) for p in lanes]
    for p in lanes:
        here = lane(inside_value, p)
        speed = lane(f"(v2[{p}] - {c_text(solved.a)} * v1[{p}]) / {c_text(solved.e)}", p)
        lines += [
            f"    worst[{p}] = {here};",
            f"    u2[{p}] = worst[{p}] < 1.0 ? {speed} : 0.0;",
        ]
    lines.append("}")
    return "\n".join(lines)


def point_function(n: int) -> str:
    """nh_chain<n>_point: cosines, sines, worst squared cosine and (optionally) a, e from z."""
    base, transform = point_body(n, "z[{c}]", "point->{name}[{j}]")
    base = [line.replace("[]", "") for line in base]
    transform = [line.replace("[]", "") for line in transform]
    return "\n".join(
        [
            f"static bool nh_chain{n}_point(const double *k, const double *z, bool transform, ChainPoint *point) {{",
            *base,
            "    point->sine[0] = point->a = point->e = NAN;",
            "    if (!(point->worst < 1.0)) return false;",
            "    if (!transform) return true;",
            *transform,
            "    return true;",
            "}",
        ]
    )


def configuration_function(n: int) -> str:
    """nh_chain<n>_configuration: z2..z_n, a and e from the joints' cosines and sines."""
    em = Emitter()
    z: dict[int, Value] = {}

    def solve(j: int, order: int, end: Affine) -> tuple[Value, Value]:
        c, s = f"cosine[{j}]", f"sine[{j}]"
        z[j + 1] = em.mul(float(math.factorial(order)), em.add(end.value, em.mul(end.slope, c)))
        return c, s

    _, _, a, e = chain_steps(em, n, solve)
    outputs = [z[c] for c in range(1, n)]
    done: set[str] = set()
    lines = [
        f"static void nh_chain{n}_configuration(const double *k, const double *cosine,",
        "                                       const double *sine, double *z, double *a, double *e) {",
        *em.emit([*outputs, a, e], done),
    ]
    lines += [f"    z[{c}] = {c_text(z[c])};" for c in range(1, n)]
    lines += [f"    *a = {c_text(a)};", f"    *e = {c_text(e)};", "}"]
    return "\n".join(lines)


def render_source() -> str:
    """chain_form.h: the functions for every n, static, for chain.c to include (after chain.h,
    whose ChainPoint they fill)."""
    parts = [
        "/* Generated by fmu_src/chain_form.py from the chained form's recursion: do not edit. */",
        "#ifndef NH_CHAIN_FORM_H",
        "#define NH_CHAIN_FORM_H",
        "",
        "#include <math.h>",
        "#include <stdbool.h>",
        "",
    ]
    for n in range(MIN_JOINTS, MAX_JOINTS + 1):
        parts += [point_function(n), "", scan_function(n), "", configuration_function(n), ""]
    parts.append("#endif")
    return "\n".join(parts) + "\n"


if __name__ == "__main__":
    import sys

    sys.stdout.write(render_source())
