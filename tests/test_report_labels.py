"""The report's log axes are labelled in plain text (no mathtext to parse), and read as before."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest

from nhstudy.report import PlainLogLabels, _png, superscript_exponent


@pytest.mark.parametrize(
    ("label", "shown"),
    [
        ("1e−09", "10⁻⁹"),
        ("2e−09", "2×10⁻⁹"),
        ("1e+05", "10⁵"),
        ("2.5e+05", "2.5×10⁵"),
        ("1e-12", "10⁻¹²"),
        ("100", "100"),
        ("0.01", "0.01"),
        ("", ""),
    ],
)
def test_e_notation_becomes_a_power_of_ten(label, shown):
    assert superscript_exponent(label) == shown


def _tick_labels(figure: plt.Figure) -> list[str]:
    figure.canvas.draw()
    return [t.get_text() for t in figure.axes[0].get_yticklabels() if t.get_text()]


def _log_figure() -> plt.Figure:
    figure, axes = plt.subplots()
    axes.semilogy(np.arange(7), np.logspace(-9, -3, 7))
    return figure


def test_log_axes_of_a_report_figure_have_plain_text_labels():
    figure = _log_figure()
    assert _png(figure).startswith('<img alt="plot" src="data:image/png;base64,')
    assert isinstance(figure.axes[0].yaxis.get_major_formatter(), PlainLogLabels)
    labels = _tick_labels(figure)
    assert "10⁻⁶" in labels and "10⁻⁹" in labels
    assert not any("$" in label for label in labels)


def test_negative_control_matplotlibs_own_log_labels_are_mathtext():
    """The figure above, without the report's formatter: the labels the change replaced."""
    labels = _tick_labels(_log_figure())
    assert any(label.startswith("$") for label in labels)


def test_labels_between_decades_keep_their_mantissa():
    """Less than a decade on the axis: matplotlib labels minor ticks, and so must the report."""
    figure, axes = plt.subplots()
    axes.semilogy([0, 1], [2e-9, 8e-9])
    axes.yaxis.set_major_formatter(PlainLogLabels())
    axes.yaxis.set_minor_formatter(PlainLogLabels(labelOnlyBase=False))
    figure.canvas.draw()
    minor = [t.get_text() for t in axes.yaxis.get_minorticklabels() if t.get_text()]
    plt.close(figure)
    assert "2×10⁻⁹" in minor and all("×10⁻⁹" in label for label in minor)
