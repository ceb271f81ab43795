"""The book's figures draw what they are given, on transparent backgrounds, outside pyplot."""

import matplotlib.pyplot as plt
import numpy as np
import torch
from matplotlib.colors import to_rgba

from acbook.book import plots


def _lines(fig):
    return [ln for ax in fig.axes for ln in ax.get_lines()]


def test_style_reads_on_light_and_dark_pages():
    fig = plots.curves([{"x": [0, 1], "y": [0, 1], "label": "a"}], xlabel="x", ylabel="y")
    assert to_rgba(fig.get_facecolor())[3] == 0 and to_rgba(fig.axes[0].get_facecolor())[3] == 0
    grey = to_rgba(plots.GREY)
    assert to_rgba(fig.axes[0].xaxis.label.get_color()) == grey
    assert plt.get_fignums() == []  # not left open in pyplot: shown once, as the cell's value


def test_curves_draw_the_given_points_and_legend():
    x = np.arange(5.0)
    fig = plots.curves([{"x": x, "y": x**2, "style": "o", "label": "squares"},
                        {"x": torch.tensor(x), "y": torch.tensor(2 * x), "label": "double"}],
                       xlabel="n", ylabel="value", refs=[("exact", "--")], hlines=[(3.0, "C1", ":")],
                       logy=False)
    lines = _lines(fig)
    np.testing.assert_array_equal(lines[0].get_ydata(), [0, 1, 4, 9, 16])
    np.testing.assert_array_equal(lines[1].get_ydata(), [0, 2, 4, 6, 8])
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert labels == ["squares", "double", "exact"]
    assert fig.axes[0].get_xlabel() == "n"


def test_step_weights_one_bar_per_step_and_estimator():
    fig = plots.step_weights(["a", "b", "c"], {"one": [1.0, -2.0, 3.0], "two": torch.tensor([0.5, 0, 1])},
                             boundaries=[2])
    heights = [p.get_height() for p in fig.axes[0].patches]
    assert heights == [1.0, -2.0, 3.0, 0.5, 0.0, 1.0]


def test_gamma_weights_follow_gamma_to_the_k():
    fig = plots.gamma_weights([0.5, 0.9], horizon=20)
    curve = _lines(fig)[0]
    np.testing.assert_allclose(curve.get_ydata(), 0.5 ** np.arange(21))


def test_value_grid_prints_each_value_and_terminal_label():
    values = torch.arange(9, dtype=torch.float64)
    terminal = torch.zeros(9, dtype=torch.bool)
    terminal[2] = True
    fig = plots.value_grid(values, terminal, {2: "goal"}, [{"up": 0.5, "left": 0.5}] * 9)
    texts = [t.get_text() for t in fig.axes[0].texts]
    assert "goal" in texts and "8.0" in texts and "2.0" not in texts


def test_bias_variance_bars_match_the_measurements():
    m = {"MC": {"bias": 0.1, "se_bias": 0.01, "var": 4.0, "se_var": 0.1},
         "TD": {"bias": 1.0, "se_bias": 0.02, "var": 0.5, "se_var": 0.01}}
    fig = plots.bias_variance_bars(["MC", "TD"], m, {"MC": (0, 4), "TD": (1, 0.5)}, colors=["C1", "C0"])
    assert [p.get_height() for p in fig.axes[0].patches] == [0.1, 1.0]
    assert [p.get_height() for p in fig.axes[1].patches] == [4.0, 0.5]


def test_a_plot_renders_as_one_transparent_png():
    import io

    from PIL import Image

    plot = plots.curves([{"x": [0, 1], "y": [1, 0]}], xlabel="x", ylabel="y")
    png = plot._repr_png_()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    img = Image.open(io.BytesIO(png)).convert("RGBA")
    assert img.getpixel((0, 0))[3] == 0  # the corner is transparent: the page's colour shows through
    assert "acbook plot" in repr(plot)


def test_curves_error_bars_span_mean_plus_minus_yerr():
    fig = plots.curves([{"x": [2.0, 3.0], "y": [10.0, 20.0], "yerr": [1.0, 4.0], "style": "s", "label": "pub"}],
                       xlabel="x", ylabel="y")
    (bars,) = [c for c in fig.axes[0].collections if len(c.get_segments()) == 2]
    spans = sorted((seg[:, 1].min(), seg[:, 1].max()) for seg in bars.get_segments())
    assert spans == [(9.0, 11.0), (16.0, 24.0)]
    np.testing.assert_array_equal(_lines(fig)[0].get_ydata(), [10.0, 20.0])
    assert [t.get_text() for t in fig.axes[0].get_legend().get_texts()] == ["pub"]


def test_curves_band_fills_between_the_given_bounds():
    x = np.arange(4.0)
    fig = plots.curves([{"x": x, "y": x, "band": (x - 1, x + 2), "band_label": "band", "label": "mid"}],
                       xlabel="x", ylabel="y", title="t")
    (band,) = fig.axes[0].collections
    verts = band.get_paths()[0].vertices
    assert verts[:, 1].min() == -1 and verts[:, 1].max() == 5  # from x − 1 at 0 to x + 2 at 3
    assert fig.axes[0].get_title() == "t"
    assert [t.get_text() for t in fig.axes[0].get_legend().get_texts()] == ["mid", "band"]


def test_panels_one_axis_per_spec_legend_in_the_first():
    specs = [{"series": [{"x": [0, 1], "y": [1, 2], "label": "a"}], "ylabel": "left", "logy": True},
             {"series": [{"x": [0, 1], "y": [3, 4]}], "ylabel": "right", "hlines": [(3.5, "C1", ":")]}]
    fig = plots.panels(specs, xlabel="step")
    left, right = fig.axes
    assert left.get_yscale() == "log" and right.get_yscale() == "linear"
    assert left.get_ylabel() == "left" and right.get_xlabel() == "step"
    assert left.get_legend() is not None and right.get_legend() is None
    np.testing.assert_array_equal(right.get_lines()[0].get_ydata(), [3, 4])
    assert right.get_lines()[1].get_ydata()[0] == 3.5  # the guide


def test_corridor_fits_shade_the_hidden_cells_and_draw_each_critic():
    x = np.linspace(0, 1, 5)
    fig = plots.corridor_fits(x, -x, {"features": -x + 0.1, "table": np.zeros(5), "mlp": -2 * x},
                              hidden=[1, 3])
    ax = fig.axes[0]
    spans = [p.get_x() for p in ax.patches if p.get_width() > 0]
    np.testing.assert_allclose(spans, [0.125, 0.625])  # cells at 0.25 and 0.75, half a cell each side
    ys = [ln.get_ydata() for ln in ax.get_lines()]
    np.testing.assert_allclose(ys[0], -x)
    np.testing.assert_allclose(ys[3], -2 * x)
    assert [t.get_text() for t in ax.get_legend().get_texts()] == [
        "exact V (policy evaluation)", "features", "table", "mlp", "cells without targets"]


def test_td_divergence_draws_absolute_values_on_a_log_axis():
    k = np.arange(3)
    fig = plots.td_divergence(k, [1.0, -2.0, 4.0], [1.0, 1.5, 1.9], torch.tensor([1.0, 0.5, 0.25]))
    ax = fig.axes[0]
    assert ax.get_yscale() == "log"
    np.testing.assert_array_equal(ax.get_lines()[0].get_ydata(), [1, 2, 4])
    np.testing.assert_array_equal(ax.get_lines()[2].get_ydata(), [1, 0.5, 0.25])


def test_importance_costs_floor_is_exp_kl_and_markers_are_placed():
    kl = np.array([0.0, 1.0, 2.0])
    fig = plots.importance_costs(kl, [1, 3, 9], [1, 2, 1.5], sampled=([1.0], [3.1], [2.1]),
                                 lecture=(1.5, 5.0))
    lines = fig.axes[0].get_lines()
    np.testing.assert_allclose(lines[1].get_ydata(), [1, np.e, np.e**2])
    assert list(lines[5].get_xdata()) == [1.5] and list(lines[5].get_ydata()) == [5.0]


def test_reuse_steps_kl_starts_at_step_one_and_threshold_dotted():
    fig = plots.reuse_steps({"plain": ([1, 2, 4], [0.1, 0.3], False),
                             "stop": ([1, 1.5], [0.03], True)}, target_kl=0.02)
    w_ax, kl_ax = fig.axes
    np.testing.assert_array_equal(w_ax.get_lines()[0].get_xdata(), [0, 1, 2])
    np.testing.assert_array_equal(kl_ax.get_lines()[0].get_xdata(), [1, 2])
    assert w_ax.get_lines()[1].get_marker() == "o" and w_ax.get_lines()[0].get_marker() == "None"
    assert kl_ax.get_lines()[-1].get_ydata()[0] == 0.02


def test_clip_objective_one_panel_per_advantage_with_the_unclipped_line():
    w = np.linspace(0.5, 1.5, 11)
    obj = {1.0: np.minimum(w, np.clip(w, 0.8, 1.2)), -1.0: np.minimum(-w, -np.clip(w, 0.8, 1.2))}
    fig = plots.clip_objective(w, obj, eps=0.2)
    assert [ax.get_title() for ax in fig.axes] == ["Â = +1", "Â = -1"]
    np.testing.assert_allclose(fig.axes[1].get_lines()[0].get_ydata(), -w)
    np.testing.assert_allclose(fig.axes[0].get_lines()[1].get_ydata(), obj[1.0])
    edges = sorted(ln.get_xdata()[0] for ln in fig.axes[0].get_lines()[2:])
    np.testing.assert_allclose(edges, [0.8, 1.2])


def test_epoch_weights_three_panels_from_the_given_statistics():
    e = np.arange(3)
    q = np.array([[1, 1, 1], [0.9, 1.0, 1.1], [0.8, 1.0, 1.3]])
    fig = plots.epoch_weights(e, q, [1, 0.7, 0.5], [1, 1.4, 1.9], [0, 0.1, 0.2], [0, 0.01, 0.03])
    spread, frac, kl = fig.axes
    np.testing.assert_array_equal(spread.get_lines()[0].get_ydata(), [1, 1.0, 1.0])
    np.testing.assert_array_equal(spread.get_lines()[2].get_ydata(), [1, 1.4, 1.9])
    assert len(spread.collections) == 1  # the 5–95 % band
    np.testing.assert_array_equal(frac.get_lines()[0].get_ydata(), [0, 0.1, 0.2])
    np.testing.assert_array_equal(kl.get_lines()[0].get_ydata(), [0, 0.01, 0.03])
    assert kl.get_ylabel() == "approx KL(old ‖ new)"


def test_learning_curves_title():
    def draw(ax, c, ylabel):
        ax.plot(c["x"], c["y"])
        ax.set_ylabel(ylabel)

    fig = plots.learning_curves({"x": [0, 1], "y": [2, 3]}, ylabel="r", title="CartPole", plot=draw)
    assert fig.axes[0].get_title() == "CartPole" and fig.axes[0].get_ylabel() == "r"


# Chapter 10's figures.

def test_curve_panels_draw_error_bars_guides_and_scales():
    fig = plots.curve_panels([
        {"series": [{"x": [1, 2, 4], "y": [1.0, 4.0, 16.0], "yerr": [0.1, 0.2, 0.4], "label": "m"}],
         "xlabel": "d", "ylabel": "ratio", "xscale": "log", "yscale": "log"},
        {"series": [{"x": [0, 1], "y": [-5.0, 3.0]}], "xlabel": "t", "ylabel": "v", "yscale": "symlog",
         "hlines": [(-1.0, "C2", "--", "target")]}])
    left, right = fig.axes
    assert (left.get_xscale(), left.get_yscale(), right.get_yscale()) == ("log", "log", "symlog")
    bars = left.containers[0]  # the errorbar container: data line, caps, bar lines
    np.testing.assert_array_equal(bars.lines[0].get_ydata(), [1, 4, 16])
    segments = bars.lines[2][0].get_segments()
    np.testing.assert_allclose([s[:, 1] for s in segments], [[0.9, 1.1], [3.8, 4.2], [15.6, 16.4]])
    np.testing.assert_array_equal(right.get_lines()[0].get_ydata(), [-5, 3])
    assert right.get_lines()[1].get_ydata()[0] == -1.0  # the guide
    assert [t.get_text() for t in right.get_legend().get_texts()] == ["target"]
    assert plt.get_fignums() == []


def test_estimator_variance_ratio_draws_closed_form_and_measurements():
    fig = plots.estimator_variance_ratio([1, 2], np.array([3.0, 8.0]), np.array([0.3, 0.5]),
                                         np.arange(1, 3), [3.75, 8.0])
    ax = fig.axes[0]
    np.testing.assert_array_equal(ax.get_lines()[0].get_ydata(), [3.75, 8.0])
    np.testing.assert_array_equal(ax.containers[0].lines[0].get_ydata(), [3.0, 8.0])
    assert (ax.get_xscale(), ax.get_yscale()) == ("log", "log")


def test_twin_critic_bias_draws_each_critic_and_the_returns():
    b_twin = np.array([[1.0, 2.0, 0.5], [3.0, 4.0, 2.5]])  # Q1 − G, Q2 − G, min − G per probe
    b_single = np.array([[5.0, 6.0, 4.0], [7.0, 8.0, 6.0]])
    fig = plots.twin_critic_bias([10, 20], b_twin, [10, 20], torch.tensor(b_single),
                                 {"twin": ([200, 400], [-900.0, -300.0]), "single": ([200, 400], [-1.0, -2.0])})
    left, right = fig.axes
    drawn = [list(ln.get_ydata()) for ln in left.get_lines()[:5]]
    assert drawn == [[0.5, 2.5], [1.0, 3.0], [2.0, 4.0], [5.0, 7.0], [6.0, 8.0]]
    assert left.get_yscale() == "symlog"
    assert [list(ln.get_ydata()) for ln in right.get_lines()] == [[-900.0, -300.0], [-1.0, -2.0]]


def test_temperature_runs_draw_alpha_entropy_target_and_returns():
    runs = {"auto": ([1.0, 0.5, 0.25], [0.3, -0.2, -0.8], ([200], [-1000.0])),
            "α = 0.2": ([0.2, 0.2, 0.2], [0.1, 0.0, -0.1], ([200], [-800.0]))}
    fig = plots.temperature_runs(runs, target=-1.0)
    a_ax, e_ax, r_ax = fig.axes
    assert [list(ln.get_ydata()) for ln in a_ax.get_lines()] == [[1.0, 0.5, 0.25], [0.2, 0.2, 0.2]]
    assert a_ax.get_yscale() == "log"
    assert list(e_ax.get_lines()[0].get_ydata()) == [0.3, -0.2, -0.8]
    assert e_ax.get_lines()[2].get_ydata()[0] == -1.0  # the target entropy
    assert [t.get_text() for t in e_ax.get_legend().get_texts()] == ["auto", "α = 0.2", "target −|A|"]
    assert [list(ln.get_ydata()) for ln in r_ax.get_lines()] == [[-1000.0], [-800.0]]


def test_estimator_variances_draws_one_bar_per_estimator_and_the_exact_marks():
    fig = plots.estimator_variances(["a", "b"], np.array([100.0, 4.0]), torch.tensor([5.0, 0.2]), [98.0, 4.1])
    ax = fig.axes[0]
    np.testing.assert_array_equal([p.get_width() for p in ax.patches], [100.0, 4.0])
    np.testing.assert_array_equal(ax.collections[-1].get_offsets()[:, 0], [98.0, 4.1])
    assert ax.get_xscale() == "log"
    assert sorted(t.get_text() for t in ax.get_yticklabels()) == ["a", "b"]


def test_panels_take_their_own_limits_scales_and_labels():
    fig = plots.panels([{"series": [{"x": [1, 10, 100], "y": [1, 2, 3]}], "ylabel": "a", "logx": True},
                        {"series": [{"x": [0, 5], "y": [0, 1]}], "ylabel": "b", "xlim": (0, 2),
                         "xlabel": "seconds"}], xlabel="steps", sharex=False)
    left, right = fig.axes
    assert left.get_xscale() == "log" and right.get_xscale() == "linear"
    assert right.get_xlim() == (0, 2)
    assert left.get_xlabel() == "steps" and right.get_xlabel() == "seconds"


def test_panel_grid_rows_of_panels_each_with_its_own_scale_and_a_legend_per_row():
    band = {"x": [1, 10, 100], "y": [1, 2, 3], "band": ([0, 1, 2], [2, 3, 4]), "label": "run"}
    rows = [[{"series": [band], "logx": True, "ylabel": "return", "xlabel": "steps", "title": "PPO"},
             {"series": [{"x": [0, 0.5], "y": [1, 3]}], "vlines": [(0.8, "C1", ":")], "xlabel": "hours"}],
            [{"series": [{"x": [1, 2], "y": [5, 6], "yerr": [1, 1], "style": "s", "label": "published"}],
              "xlabel": "steps"},
             {"series": [{"x": [0, 1], "y": [5, 7]}], "xlabel": "hours"}]]
    fig = plots.panel_grid(rows, sharey="row")
    (a, b), (c, d) = np.array(fig.axes).reshape(2, 2)
    assert a.get_xscale() == "log" and b.get_xscale() == "linear" and a.get_title() == "PPO"
    assert a.get_legend() is not None and b.get_legend() is None and c.get_legend() is not None
    assert b.get_lines()[-1].get_xdata()[0] == 0.8                       # the guide
    assert a.get_ylim() == b.get_ylim() and c.get_ylim() == d.get_ylim()   # one y axis per row
    assert a.get_xlabel() == "steps" and d.get_xlabel() == "hours"


def test_decision_tree_draws_every_box_and_labelled_arrow():
    nodes = {"q": (0.5, 0.8, "expensive steps?", "question"), "a": (0.25, 0.2, "SAC", "SAC"),
             "b": (0.75, 0.2, "PPO", "PPO")}
    fig = plots.decision_tree(nodes, [("q", "a", "yes"), ("q", "b", "no")])
    ax = fig.axes[0]
    texts = [t.get_text() for t in ax.texts]
    assert {"expensive steps?", "SAC", "PPO", "yes", "no"} <= set(texts)
    assert len([c for c in ax.get_children() if type(c).__name__ == "Annotation"]) == 2
    boxed = [t for t in ax.texts if t.get_bbox_patch() is not None]
    assert len(boxed) == 3 and all(to_rgba(t.get_bbox_patch().get_facecolor())[3] == 1 for t in boxed)
    assert to_rgba(fig.get_facecolor())[3] == 0
