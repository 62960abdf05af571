"""Study-file filters: our own grammar, checked against pandas' query on trusted strings (the
oracle), and refusing everything that is not a plain condition."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from nhstudy.filters import MAX_LENGTH, FilterError, select


@pytest.fixture(scope="module")
def frame() -> pd.DataFrame:
    rng = np.random.default_rng(3)
    return pd.DataFrame(
        {
            "k": rng.choice([0.3, 0.5, 0.9], 50),
            "T": rng.choice([10.0, 20.0], 50),
            "method": rng.choice(["newton", "exact", "robust"], 50),
            "case_index": np.arange(50),
            "feasible": rng.choice([True, False], 50),
        }
    )


@pytest.mark.parametrize(
    "text",
    [
        "k > 0.4",
        "method == 'exact' and (k == 0.3 or k == 0.9)",
        "case_index < 6",
        'not (T == 10.0) or method != "newton"',
        "k >= 0.5 and T <= 10",
        "method in ['exact', 'robust']",
        "method not in ['exact']",
        "case_index > -1 and not feasible",
        "feasible",
        "k == 1e-1 * 3",
    ],
)
def test_agrees_with_pandas_query_on_trusted_filters(frame, text):
    if text == "k == 1e-1 * 3":  # arithmetic is not in the grammar
        with pytest.raises(FilterError):
            select(frame, text)
        return
    expected = (
        frame.eval(text.replace("not feasible", "~feasible")).to_numpy()
        if "in [" not in text
        else frame.query(text).index
    )
    got = select(frame, text)
    if "in [" in text:
        assert list(frame.index[got]) == list(expected)
    else:
        assert list(got) == list(expected)
    assert 0 < got.sum() < len(frame) or text == "case_index > -1 and not feasible"


ATTACKS = [
    "k > 0 or @Path('/tmp/x').write_text('written') > 0",
    "__import__('os').system('touch /tmp/x')",
    "k.__class__",
    "k.mro()",
    "method.str.len() > 0",
    "(lambda: 1)()",
    "k > 0 and open('/etc/passwd')",
    "`k` > 0",
    "k > 0; import os",
    "@k",
    "k[0] > 0",
    "k if k else k",
    "1 +",
    "((((k > 0",
    "k > 0)",
    "k ==",
    "in [1]",
    "k in 1",
    "k in []",
    "nosuchcolumn > 1",
    "'unterminated",
    "",
]


@pytest.mark.parametrize("text", ATTACKS)
def test_refuses_code_and_garbage(frame, text, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    # The attacks that write aim at a marker of this test's own: a shared /tmp/x left by anyone
    # else (a file or a directory) can neither fail nor pass the test.
    marker = tmp_path / "attacked"
    with pytest.raises(FilterError):
        select(frame, text.replace("/tmp/x", str(marker)))
    assert not marker.exists()


def test_bounds_length_and_depth(frame):
    with pytest.raises(FilterError, match="characters"):
        select(frame, "k > 0 and " * (MAX_LENGTH // 10) + "k > 0")
    with pytest.raises(FilterError, match="nested"):
        select(frame, "(" * 100 + "k > 0" + ")" * 100)
    with pytest.raises(FilterError, match="nested"):
        select(frame, "not " * 100 + "feasible")


@settings(max_examples=300, deadline=None)
@given(st.text(max_size=80))
def test_random_text_is_a_mask_or_a_filter_error(text):
    frame = pd.DataFrame({"k": [0.3, 0.5], "method": ["a", "b"]})
    try:
        mask = select(frame, text)
    except FilterError:
        return
    assert mask.dtype == bool and len(mask) == 2
