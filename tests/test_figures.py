"""The figures say what they show: a one-sample run keeps labelled values, a wide one a log axis."""

import matplotlib

matplotlib.use("Agg")

import flexarm_sym as fa  # noqa: E402
from flexarm_sym.report.figures import plot_voltage  # noqa: E402


def test_voltage_axis_is_labelled_for_a_run_of_one_sample_and_logarithmic_for_a_wide_one():
    """The paper preset stops at t = 0 with v = -7.6e6 V: on a symmetric-log axis that single
    value's narrow range held no tick, and the figure showed no number at all."""
    paper = fa.simulate(fa.preset("paper"))
    assert len(paper.t) == 1
    ax = plot_voltage(paper)
    ax.figure.canvas.draw()
    low, high = ax.get_ylim()
    assert ax.get_yscale() == "linear" and any(low <= tick <= high for tick in ax.get_yticks())
    designed = fa.simulate(fa.preset("designed").replace({"simulation.t_final": 1.0}))
    assert plot_voltage(designed).get_yscale() == "symlog"  # |v| reaches 3 kV from 0
