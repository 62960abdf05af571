"""The planner's domain scan, compiled from the FMU's own sources with a small C harness."""

from __future__ import annotations

import subprocess
import zipfile
from pathlib import Path

import fmpy

from nhstudy.fmu import fmu_path

# A path whose second chained coordinate is off the scale (1e300 t) after t = 0: every sample
# but the first has an infinite squared cosine. The plan holds a margin from before; a scan with
# no give-up threshold must replace it with the margin of that path (none: -inf), not stop at
# the first infinite sample and leave it (it did, and exact then compared a stale margin).
HARNESS = r"""
#include "planner.c"
#include <stdio.h>
int main(void) {
    double q[NH_STATES] = {0.0};
    for (int j = 1; j < NH_JOINTS; j++) q[j] = 1.2 + 0.05 * j;
    Plan plan;
    memset(&plan, 0, sizeof plan);
    plan.discs = nh_discs_uniform(0.5844);
    plan.T = 1.0;
    plan.coefficients = NH_COEFFICIENTS;
    double z[NH_CHAIN];
    nh_to_chained(&plan.discs, q, z);
    for (int c = 0; c < NH_CHAIN; c++) plan.poly[c][0] = z[c];
    plan.poly[1][1] = 1e300;
    plan.margin.min_sin = plan.margin.min_slack = 0.7;
    double worst = scan_path(&plan, 101, INFINITY);
    printf("%.17g %.17g %.17g\n", worst, nh_margin_value(plan.margin), plan.max_abs_u[1]);
    plan.poly[1][1] = 0.0; /* the path stands still at q: a finite, positive margin */
    worst = scan_path(&plan, 101, INFINITY);
    printf("%.17g %.17g\n", worst, nh_margin_value(plan.margin));
    return 0;
}
"""


def test_a_scan_without_threshold_sets_the_margin_of_an_overflowing_path(tmp_path: Path) -> None:
    with zipfile.ZipFile(fmu_path()) as archive:
        for name in archive.namelist():
            if name.startswith("sources/"):
                archive.extract(name, tmp_path)
    sources = tmp_path / "sources"
    (tmp_path / "harness.c").write_text(HARNESS)
    others = [str(p) for p in sorted(sources.glob("*.c")) if not p.name.startswith(("fmi", "model", "planner"))]
    binary = tmp_path / "harness"
    headers = Path(fmpy.__file__).parent / "c-code"
    command = ["cc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", f"-I{sources}", f"-I{headers}"]
    subprocess.run([*command, str(tmp_path / "harness.c"), *others, "-o", str(binary), "-lm"], check=True)
    overflowing, standing = subprocess.run(
        [str(binary)], check=True, capture_output=True, text=True
    ).stdout.splitlines()
    worst, margin, _ = (float(v) for v in overflowing.split())
    assert worst == float("inf")
    assert margin == float("-inf")  # not the stale 0.7
    worst, margin = (float(v) for v in standing.split())
    assert 0.0 < worst < 1.0 and 0.0 < margin < 1.0
    assert abs(margin - (1.0 - worst**0.5)) < 1e-15
