"""The book's figures: one function per figure, each returning a :class:`Plot` (a PNG on the page).

Importing this module sets the book's style: transparent backgrounds and mid-grey text, axes and
grid, so a figure reads on the light page and on the dark one. The functions take the numbers the
chapter computed and only draw them; nothing here computes a result. See the chapters that call them.
"""

from __future__ import annotations

import functools
import io
import math

import matplotlib
import numpy as np
from matplotlib.figure import Figure

GREY = "#808080"  # reads on white and on the theme's dark background
STYLE = {
    "figure.facecolor": "none", "axes.facecolor": "none", "savefig.facecolor": "none",
    "savefig.transparent": True, "text.color": GREY, "axes.labelcolor": GREY, "axes.edgecolor": GREY,
    "xtick.color": GREY, "ytick.color": GREY, "grid.color": GREY, "grid.alpha": 0.3,
    "legend.frameon": False, "legend.labelcolor": GREY, "figure.dpi": 100,
    "axes.prop_cycle": matplotlib.cycler(color=["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd",
                                                "#8c564b", "#e377c2", "#17becf"]),
}
matplotlib.rcParams.update(STYLE)


class Plot:
    """A figure as a cell's value: rendered once as PNG (transparent), whatever backend is active.

    Attribute access goes to the matplotlib Figure (``plot.axes``, ``plot.savefig``...).
    """

    def __init__(self, figure: Figure, dpi: int = 110):
        self.figure, self.dpi = figure, dpi

    def __getattr__(self, name):
        return getattr(self.figure, name)

    def _repr_png_(self) -> bytes:
        buf = io.BytesIO()
        self.figure.savefig(buf, format="png", dpi=self.dpi, bbox_inches="tight", transparent=True)
        return buf.getvalue()

    def __repr__(self) -> str:
        w, h = self.figure.get_size_inches()
        return f"<acbook plot {w:g}x{h:g} in, {len(self.figure.axes)} axes>"


def _plot(fn):
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        fig = fn(*args, **kwargs)
        return fig if isinstance(fig, Plot) else Plot(fig)
    return wrapper


def _subplots(*grid, figsize, **kw):
    """A figure outside pyplot: shown once, as the cell's value, and never left open."""
    fig = Figure(figsize=figsize)
    return fig, fig.subplots(*grid, **kw)


def _np(x):
    return x.detach().cpu().numpy() if hasattr(x, "detach") else np.asarray(x)


@_plot
def step_weights(labels, bars, boundaries):
    """Grouped bars of per-step policy-gradient weights, one group per step (chapter 1).

    ``bars`` maps an estimator's name to its weights (one per label); ``boundaries`` are the indices
    where a new trajectory starts (dotted separators).
    """
    x = np.arange(len(labels))
    fig, ax = _subplots(figsize=(9, 4.2))
    width = 0.8 / len(bars)
    for k, (name, w) in enumerate(bars.items()):
        ax.bar(x + (k - (len(bars) - 1) / 2) * width, _np(w), width=width, label=name)
    for edge in boundaries:
        ax.axvline(edge - 0.5, color=GREY, lw=0.6, ls=":")
    ax.axhline(0, color=GREY, lw=0.8)
    ax.set_xticks(x, labels, rotation=30, ha="right", fontsize=8)
    ax.set_ylabel("weight on ∇ log π(a|s)")
    ax.legend(fontsize=8, loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=3)
    fig.tight_layout()
    return fig


_ARROW = {"up": (0, -1), "down": (0, 1), "left": (-1, 0), "right": (1, 0)}


@_plot
def value_grid(values, terminal, labels, policy, shape=(3, 3)):
    """A gridworld's state values with the policy's arrows (chapter 2).

    ``values`` per state in row-major order; ``terminal`` a bool per state; ``labels`` maps a
    terminal state's index to its text; ``policy[s]`` maps an action name (up/down/left/right) to
    its probability.
    """
    v, ends = _np(values).reshape(shape), _np(terminal).reshape(shape).astype(bool)
    fig, ax = _subplots(figsize=(4.6, 4.6))
    ax.imshow(np.where(ends, np.nan, v), cmap="YlGn", vmin=0, vmax=12)
    ax.imshow(np.where(ends, 1.0, np.nan), cmap="Greys", vmin=0, vmax=3)
    for s in range(v.size):
        r, c = divmod(s, shape[1])
        if ends[r, c]:
            ax.text(c, r, labels[s], ha="center", va="center", color="black")
            continue
        ax.text(c, r + 0.05, f"{v[r, c]:.1f}", ha="center", va="center", fontsize=14, weight="bold",
                color="black")
        for a, p in policy[s].items():
            if p > 0:
                dx, dy = _ARROW[a]
                ax.arrow(c + 0.2 * dx, r + 0.2 * dy, 0.15 * dx, 0.15 * dy, width=0.045 * float(p),
                         head_width=0.1, color="tab:blue", length_includes_head=True)
    ax.set_xticks(range(shape[1])), ax.set_yticks(range(shape[0]))
    ax.set_xticks(np.arange(-0.5, shape[1]), minor=True)
    ax.set_yticks(np.arange(-0.5, shape[0]), minor=True)
    ax.grid(which="minor", color=GREY, lw=1, alpha=1)
    ax.tick_params(which="both", length=0)
    ax.set_xlabel("column"), ax.set_ylabel("row")
    return fig


@_plot
def variance_vs_baseline(panels, value):
    """Total variance of the gradient estimate against the baseline b, one panel per range (chapter 2).

    ``panels`` is a list of ``(title, curves)`` where ``curves`` maps a policy name to
    ``(b grid, variances, b*, variance at b*)``; ``value`` is V(s), drawn as a dashed line.
    """
    fig, axes = _subplots(1, len(panels), figsize=(9, 3.4))
    colours = {}
    for ax, (title, curves) in zip(np.atleast_1d(axes), panels):
        for name, (bs, var, b_star, var_star) in curves.items():
            c = colours.setdefault(name, f"C{len(colours)}")
            ax.plot(_np(bs), _np(var), color=c, label=f"Var(b), {name}")
            ax.plot([b_star], [var_star], "o", color=c, label=f"b* = {b_star:.3f}")
        ax.axvline(value, color="tab:green", ls="--", label=f"V = {value:g}")
        ax.set_xlabel("baseline b")
        ax.set_title(title)
    axes[0].set_ylabel("total variance of ĝ")
    axes[0].legend(fontsize=8, loc="upper center")
    fig.tight_layout()
    return fig


@_plot
def advantage_histograms(samples, exact, means, titles, bins):
    """Histograms of one-step advantage samples, one panel per action, with exact and mean (chapter 3)."""
    fig, axes = _subplots(1, len(samples), figsize=(10, 2.8), sharey=True)
    for ax, x, a, m, t in zip(np.atleast_1d(axes), samples, exact, means, titles):
        x = _np(x)
        ax.hist(x, bins=bins, weights=np.full(len(x), 1 / len(x)), color="C0", alpha=0.75)
        ax.axvline(float(a), color="C3", lw=2, label="exact advantage A = Q − V")
        ax.axvline(float(m), color=GREY, ls="--", lw=1, label="mean of samples")
        ax.set(title=t, xlabel="r + V(s') − V(s)")
    axes[0].set_ylabel("fraction of samples")
    fig.legend(*axes[0].get_legend_handles_labels(), loc="upper center", ncol=2, bbox_to_anchor=(0.5, 1.1))
    fig.tight_layout()
    return fig


def _draw(ax, series, *, refs=(), vlines=(), hlines=(), logx=False, logy=False, ylim=None,
          xlim=None, xticks=None, legend="best", ncol=1):
    """Draw ``series`` (dicts, see :func:`curves`) and the guides on one axis."""
    for s in series:
        kw = {k: s[k] for k in ("color", "lw", "ms", "alpha", "label") if k in s}
        if "yerr" in s:  # markers with error bars (a published figure's mean ± sd)
            line = ax.errorbar(_np(s["x"]), _np(s["y"]), yerr=_np(s["yerr"]), fmt=s.get("style", "o"),
                               capsize=3, **kw).lines[0]
        else:
            (line,) = ax.plot(_np(s["x"]), _np(s["y"]), s.get("style", "-"), **kw)
        if "band" in s:
            lo, hi = s["band"]
            ax.fill_between(_np(s["x"]), _np(lo), _np(hi), color=line.get_color(),
                            alpha=s.get("band_alpha", 0.2), lw=0, label=s.get("band_label"))
    for label, style in refs:
        ax.plot([], [], style, color=GREY, lw=1, label=label)
    for pos, color, style in vlines:
        ax.axvline(pos, color=color, ls=style, lw=1)
    for pos, color, style in hlines:
        ax.axhline(pos, color=color, ls=style, lw=1)
    ax.set_xscale("log" if logx else "linear"), ax.set_yscale("log" if logy else "linear")
    if ylim is not None:
        ax.set_ylim(*ylim)
    if xlim is not None:
        ax.set_xlim(*xlim)
    if xticks is not None:
        ax.set_xticks(xticks)
    if legend and (any("label" in s or "band_label" in s for s in series) or refs):
        ax.legend(loc=legend, ncol=ncol, fontsize=9 if len(ax.figure.axes) == 1 else 8)
    ax.grid(True, which="both" if (logx or logy) else "major")


@_plot
def curves(series, *, xlabel, ylabel, refs=(), logx=False, logy=False, ylim=None, xlim=None,
           legend="best", ncol=1, size=(6.4, 3.6), vlines=(), hlines=(), xticks=None, title=None):
    """Lines and markers on one axis (chapters 4-9): the general figure of a quantity against another.

    ``series`` is a list of dicts with ``x``, ``y`` and optional ``label``, ``style`` (matplotlib
    format string, default "-"), ``color``, ``lw``, ``ms``, ``alpha``, and ``band`` = (low, high),
    a shaded band in the line's colour (``band_label`` names it in the legend), or ``yerr``, error
    bars at the markers (a published figure's mean ± sd). ``refs`` are
    legend-only entries ``(label, style)``; ``vlines``/``hlines`` are ``(position, color, style)``
    guides.
    """
    fig, ax = _subplots(figsize=size)
    _draw(ax, series, refs=refs, vlines=vlines, hlines=hlines, logx=logx, logy=logy, ylim=ylim,
          xlim=xlim, xticks=xticks, legend=legend, ncol=ncol)
    ax.set(xlabel=xlabel, ylabel=ylabel)
    if title:
        ax.set_title(title)
    fig.tight_layout()
    return fig


@_plot
def panels(specs, *, xlabel, size=(7.2, 3.0), sharex=True):
    """Axes side by side, each drawn like :func:`curves` (chapter 9).

    ``specs`` is a list of dicts, one per panel: ``series`` (as in :func:`curves`), ``ylabel`` and
    optional ``title``, ``logx``, ``logy``, ``hlines``, ``vlines``, ``xticks``, ``xlim``, ``ylim``,
    ``xlabel`` (this panel's, instead of the shared one) and ``legend`` (a location, or False for
    none; default: a legend in the first panel only).
    """
    fig, axes = _subplots(1, len(specs), figsize=size, sharex=sharex)
    for i, (ax, spec) in enumerate(zip(np.atleast_1d(axes), specs)):
        _draw(ax, spec["series"], logx=spec.get("logx", False), logy=spec.get("logy", False),
              hlines=spec.get("hlines", ()), vlines=spec.get("vlines", ()), xticks=spec.get("xticks"),
              xlim=spec.get("xlim"), ylim=spec.get("ylim"),
              legend=spec.get("legend", "best" if i == 0 else False))
        ax.set(xlabel=spec.get("xlabel", xlabel), ylabel=spec.get("ylabel", ""))
        if spec.get("title"):
            ax.set_title(spec["title"])
    fig.tight_layout()
    return fig


@_plot
def panel_grid(rows, *, size=(9.0, 6.0), sharex=False, sharey=False):
    """Rows of panels, each drawn as :func:`panels` draws one (chapter 11).

    ``rows`` is a list of rows, each a list of panel dicts as :func:`panels` takes them
    (``series``, ``ylabel``, ``xlabel``, ``title``, ``logx``, ``hlines``, ``vlines``, ``xlim``,
    ``ylim``, ``legend``: default, a legend in each row's first panel). ``sharex``, ``sharey``: as
    matplotlib's ("row": one y axis per row; default: each panel its own axes).
    """
    fig, axes = _subplots(len(rows), max(len(r) for r in rows), figsize=size, sharex=sharex, sharey=sharey,
                          squeeze=False)
    for i, row in enumerate(rows):
        for j, spec in enumerate(row):
            ax = axes[i][j]
            _draw(ax, spec["series"], logx=spec.get("logx", False), logy=spec.get("logy", False),
                  hlines=spec.get("hlines", ()), vlines=spec.get("vlines", ()), xticks=spec.get("xticks"),
                  xlim=spec.get("xlim"), ylim=spec.get("ylim"),
                  legend=spec.get("legend", "best" if j == 0 else False))
            ax.set(xlabel=spec.get("xlabel", ""), ylabel=spec.get("ylabel", ""))
            if spec.get("title"):
                ax.set_title(spec["title"])
    fig.tight_layout()
    return fig


@_plot
def corridor_fits(x, exact, fits, hidden):
    """Critics' values along a corridor against the exact ones, unseen cells shaded (chapter 4).

    ``fits`` maps a critic's legend label to its values, drawn in the order given as a line, dots
    and crosses; ``hidden`` are the indices of the cells that had no target.
    """
    x = _np(x)
    half = (x[1] - x[0]) / 2
    series = [{"x": x, "y": exact, "style": "-", "color": "black", "lw": 2,
               "label": "exact V (policy evaluation)"}]
    for (label, y), (style, color) in zip(fits.items(), [("-", "C2"), ("o", "C0"), ("x", "C3")]):
        series.append({"x": x, "y": y, "style": style, "color": color, "ms": 4 if style == "o" else 6,
                       "label": label})
    fig, ax = _subplots(figsize=(6.4, 3.8))
    for i in _np(hidden).tolist():
        ax.axvspan(x[i] - half, x[i] + half, color=GREY, alpha=0.2, lw=0)
    _draw(ax, series, legend=False)
    ax.axvspan(0, 0, color=GREY, alpha=0.2, label="cells without targets")
    ax.legend(loc="lower right", fontsize=9)
    ax.set(xlabel="position x in the corridor", ylabel="value")
    fig.tight_layout()
    return fig


@_plot
def td_divergence(steps, linear_one, table, linear_batch):
    """|V̂(s₁)| against TD(0) steps for the w, 2w example, on a log scale (chapter 5)."""
    series = [
        {"x": steps, "y": abs(_np(linear_one)), "color": "C3",
         "label": "linear (w, 2w), one transition: diverges"},
        {"x": steps, "y": abs(_np(table)), "color": "C0", "label": "table, same transition: converges"},
        {"x": steps, "y": abs(_np(linear_batch)), "style": "--", "color": "C2",
         "label": "linear, on-policy batch: converges"},
    ]
    return curves(series, xlabel="TD(0) steps", ylabel="|V̂(s₁)|  (= |w| for the linear critic)",
                  logy=True)


@_plot
def importance_costs(kl, second_moment, var_ratio, sampled, lecture):
    """The costs of importance weighting against KL(π‖μ), log scale (chapter 9).

    ``sampled`` is ``(kl, second moment, variance ratio)`` measured at a few drifts; ``lecture`` is
    ``(kl, second moment)`` at the lecture's example, one round marker.
    """
    kl = _np(kl)
    (kl_s, m2_s, var_s), (kl_l, m2_l) = sampled, lecture
    series = [
        {"x": kl, "y": second_moment, "color": "C0", "label": "E_μ[w²] (N / ESS for large N)"},
        {"x": kl, "y": np.exp(kl), "style": "--", "color": "C0", "lw": 1,
         "label": "exp(KL), Jensen's floor"},
        {"x": kl, "y": var_ratio, "color": "C1", "label": "gradient variance / on-policy"},
        {"x": kl_s, "y": m2_s, "style": "s", "color": "C0", "ms": 4, "label": "sampled"},
        {"x": kl_s, "y": var_s, "style": "s", "color": "C1", "ms": 4},
        {"x": [kl_l], "y": [m2_l], "style": "o", "color": "C3",
         "label": "lecture's drift (0.8 vs 0.01)"},
    ]
    return curves(series, xlabel="KL(π' ‖ π_old)", ylabel="ratio (log scale)", logy=True)


@_plot
def reuse_steps(paths, target_kl):
    """Largest weight and approx_kl of one batch after each gradient step on it (chapter 9).

    ``paths`` maps an objective's name to ``(largest weight per step from step 0, approx_kl per step
    from step 1, stopped early)``; the runs that stop early are drawn with dots, and ``target_kl``
    dotted.
    """
    weights, kls = [], []
    for i, (name, (w_max, kl, stopped)) in enumerate(paths.items()):
        style = {"style": "o-", "ms": 3} if stopped else {}
        weights.append({"x": np.arange(len(w_max)), "y": w_max, "color": f"C{i}", "label": name,
                        **style})
        kls.append({"x": np.arange(1, len(kl) + 1), "y": kl, "color": f"C{i}", **style})
    return panels([{"series": weights, "ylabel": "largest weight in the batch", "logy": True},
                   {"series": kls, "ylabel": "approx_kl on the batch (log)", "logy": True,
                    "hlines": [(target_kl, GREY, ":")]}],
                  xlabel="gradient step on the batch", size=(7.2, 3.0))


@_plot
def clip_objective(w, objectives, eps):
    """PPO's per-sample objective against the ratio, one panel per advantage (chapter 9).

    ``objectives`` maps an advantage Â to the objective on the grid ``w``; w·Â is drawn dashed and
    the clip range's edges 1 ± ``eps`` dotted.
    """
    edges = [(1 - eps, GREY, ":"), (1 + eps, GREY, ":")]
    specs = [{"series": [{"x": w, "y": _np(w) * a_hat, "style": "--", "color": GREY, "lw": 1,
                          "label": "w·Â"},
                         {"x": w, "y": obj, "color": "C0", "label": "PPO's min"}],
              "title": f"Â = {a_hat:+.0f}", "vlines": edges,
              "ylabel": "objective of one sample" if i == 0 else ""}
             for i, (a_hat, obj) in enumerate(objectives.items())]
    return panels(specs, xlabel="ratio w", size=(7.2, 3.0))


@_plot
def epoch_weights(epochs, quantiles, w_min, w_max, clip_frac, kl, clip_range=(0.8, 1.2)):
    """The weights of one batch after each epoch: spread, clip fraction, approx KL (chapter 9).

    ``quantiles`` is ``[epochs, 3]``: the 5th, 50th and 95th percentiles of the weights.
    """
    q = _np(quantiles)
    ticks = _np(epochs)[::2]
    spread = [{"x": epochs, "y": q[:, 1], "color": "C0", "label": "median",
               "band": (q[:, 0], q[:, 2]), "band_label": "5–95 %", "band_alpha": 0.3},
              {"x": epochs, "y": w_min, "style": "--", "color": "C0", "lw": 1, "label": "min, max"},
              {"x": epochs, "y": w_max, "style": "--", "color": "C0", "lw": 1}]
    return panels([
        {"series": spread, "ylabel": "w = π_new / π_old", "xticks": ticks,
         "hlines": [(edge, GREY, ":") for edge in clip_range]},
        {"series": [{"x": epochs, "y": clip_frac, "style": "o-", "color": "C1"}],
         "ylabel": "clip fraction", "xticks": ticks},
        {"series": [{"x": epochs, "y": kl, "style": "o-", "color": "C2"}],
         "ylabel": "approx KL(old ‖ new)", "xticks": ticks},
    ], xlabel="epoch", size=(9.0, 2.9))


@_plot
def bias_variance_bars(names, measured, exact, colors):
    """Bias and variance of competing targets, measured (bars with SE) against exact (chapter 5).

    ``measured[name]`` has ``bias``, ``se_bias``, ``var``, ``se_var``; ``exact[name]`` is (bias, var).
    """
    fig, (ax_b, ax_v) = _subplots(1, 2, figsize=(8.4, 3.4))
    x = np.arange(len(names))
    for ax, key, k, title in ((ax_b, "bias", 0, "bias of the target of s₁"),
                              (ax_v, "var", 1, "variance of the target of s₁")):
        ax.bar(x, [measured[n][key] for n in names], yerr=[measured[n]["se_" + key] for n in names],
               color=colors, ecolor=GREY)
        ax.scatter(x, [exact[n][k] for n in names], marker="_", s=400, color=GREY, zorder=3, label="exact")
        ax.set_xticks(x, names, fontsize=8)
        ax.set_title(title)
        ax.grid(True, axis="y")
    ax_v.set_yscale("log")
    ax_b.axhline(0, color=GREY, lw=0.5)
    ax_b.legend()
    fig.tight_layout()
    return fig


@_plot
def gamma_weights(gammas, horizon=300):
    """The weight γᵏ of a reward k steps away, with the effective horizon 1/(1−γ) dotted (chapter 7)."""
    steps = np.arange(horizon + 1)
    series = [{"x": steps, "y": g ** steps, "color": f"C{i}", "label": f"γ = {g}"} for i, g in enumerate(gammas)]
    guides = [(1 / (1 - g), f"C{i}", ":") for i, g in enumerate(gammas) if 1 / (1 - g) <= horizon]
    fig = curves(series, xlabel="delay k (steps)", ylabel="weight γᵏ", xlim=(0, horizon), ylim=(0, 1.02),
                 vlines=guides, hlines=[(1 / math.e, GREY, "-")], legend="center right")
    return fig


@_plot
def histogram_with_marks(values, *, xlabel, marks=(), point=None, bins=80, label="samples"):
    """A density histogram with dashed bounds ``marks`` and one highlighted ``point`` (chapter 7)."""
    fig, ax = _subplots(figsize=(6.4, 3.4))
    ax.hist(_np(values).ravel(), bins=bins, density=True, color="C0", alpha=0.75, label=label)
    for x in marks:
        ax.axvline(float(x), color="C3", ls="--", lw=1)
    if point is not None:
        (x, name) = point
        ax.plot([float(x)], [0.02], "^", color="C3", ms=9, label=name)
    ax.set(xlabel=xlabel, ylabel="density")
    ax.legend()
    fig.tight_layout()
    return fig


@_plot
def learning_curves(curve_set, *, ylabel, ylim=None, plot=None, title=None):
    """Training curves of several variants through ``plot(ax, curves, ylabel=...)`` (chapters 8, 9)."""
    fig, ax = _subplots(figsize=(6.4, 3.6))
    plot(ax, curve_set, ylabel=ylabel)
    if ylim is not None:
        ax.set_ylim(*ylim)
    if title:
        ax.set_title(title)
    fig.tight_layout()
    return fig


# Chapter 10: panels of curves (with error bars and symlog axes), and the chapter's three figures.

def _draw_series(ax, s):
    kw = {k: s[k] for k in ("color", "lw", "ms", "alpha", "label") if k in s}
    if "yerr" in s:
        ax.errorbar(_np(s["x"]), _np(s["y"]), yerr=_np(s["yerr"]), fmt=s.get("style", "o"), capsize=3, **kw)
    else:
        ax.plot(_np(s["x"]), _np(s["y"]), s.get("style", "-"), **kw)


@_plot
def curve_panels(panels, *, size=None, legend_size=8):
    """Side-by-side axes of lines (chapter 10), one dict per panel.

    A panel has ``series`` (dicts as in :func:`curves`, plus an optional ``yerr`` that draws error
    bars), ``xlabel``, ``ylabel``, optional ``xscale``/``yscale`` ("linear", "log", "symlog"),
    ``hlines`` of ``(position, color, style)`` or ``(position, color, style, label)``, and ``legend``
    (a location, or None for no legend; default "best" when a series is labelled).
    """
    size = size or (4.2 * len(panels) + 1.6, 3.6)
    fig, axes = _subplots(1, len(panels), figsize=size, squeeze=False)
    for ax, p in zip(axes[0], panels):
        for s in p["series"]:
            _draw_series(ax, s)
        for pos, color, style, *label in p.get("hlines", ()):
            ax.axhline(pos, color=color, ls=style, lw=0.8, **({"label": label[0]} if label else {}))
        ax.set_xscale(p.get("xscale", "linear")), ax.set_yscale(p.get("yscale", "linear"))
        ax.set(xlabel=p["xlabel"], ylabel=p["ylabel"])
        labelled = any("label" in s for s in p["series"]) or any(len(h) > 3 for h in p.get("hlines", ()))
        if p.get("legend", "best") is not None and labelled:
            ax.legend(loc=p.get("legend", "best"), fontsize=legend_size)
        ax.grid(True, which="major")
    fig.tight_layout()
    return fig


@_plot
def estimator_variance_ratio(dims, measured, err, grid, exact):
    """Variance of the score-function gradient over the reparameterized one against the action
    dimension: ``measured`` at ``dims`` with error bars ``err``, and ``exact`` on ``grid`` (chapter 10)."""
    return curve_panels([{
        "series": [{"x": grid, "y": exact, "style": "--", "color": "C0", "label": "closed form"},
                   {"x": dims, "y": measured, "yerr": err, "style": "o", "color": "C1", "label": "measured"}],
        "xlabel": "action dimension d", "ylabel": "Var(score function) / Var(reparam.)",
        "xscale": "log", "yscale": "log", "legend": "best"}], size=(6, 3.6), legend_size=10)


@_plot
def twin_critic_bias(steps_twin, bias_twin, steps_single, bias_single, returns):
    """Critic minus Monte Carlo soft return against environment steps, and training returns (chapter 10).

    ``bias_twin`` and ``bias_single`` are [probes, 3]: Q1 − G, Q2 − G and min(Q1, Q2) − G at each
    probe step; ``returns`` maps "twin" and "single" to (episode end steps, episode returns).
    """
    bt, bs = _np(bias_twin), _np(bias_single)
    left = [{"x": steps_twin, "y": bt[:, 2], "style": "-o", "color": "C0", "label": "twin: min(Q1, Q2)"},
            {"x": steps_twin, "y": bt[:, 0], "style": ":", "color": "C0", "label": "twin: Q1, Q2 alone"},
            {"x": steps_twin, "y": bt[:, 1], "style": ":", "color": "C0"},
            {"x": steps_single, "y": bs[:, 0], "style": "-s", "color": "C3", "label": "single: Q1 (used)"},
            {"x": steps_single, "y": bs[:, 1], "style": ":", "color": "C3", "label": "single: Q2 (unused)"}]
    right = [{"x": ends, "y": ret, "style": "-o", "color": c, "label": name}
             for (name, (ends, ret)), c in zip(returns.items(), ("C0", "C3"))]
    return curve_panels([
        {"series": left, "xlabel": "environment steps", "ylabel": "Q − soft Monte Carlo return",
         "yscale": "symlog", "hlines": [(0, GREY, "-")]},
        {"series": right, "xlabel": "environment steps", "ylabel": "training episode return"}],
        size=(10, 3.6))


@_plot
def temperature_runs(runs, target):
    """α, batch entropy (with the ``target`` dashed) and training returns of SAC runs (chapter 10).

    ``runs`` maps a run's name to (α per gradient step, entropy per gradient step,
    (episode end steps, episode returns)).
    """
    colours = [f"C{i}" for i in range(len(runs))]
    per = lambda k: [{"x": np.arange(len(r[k])), "y": r[k], "color": c, "label": n}
                     for (n, r), c in zip(runs.items(), colours)]
    returns = [{"x": r[2][0], "y": r[2][1], "style": "-o", "color": c, "label": n}
               for (n, r), c in zip(runs.items(), colours)]
    return curve_panels([
        {"series": per(0), "xlabel": "gradient step", "ylabel": "α", "yscale": "log", "legend": None},
        {"series": per(1), "xlabel": "gradient step", "ylabel": "entropy −log π (batch mean)",
         "hlines": [(target, GREY, "--", "target −|A|")]},
        {"series": returns, "xlabel": "environment steps", "ylabel": "training episode return"}],
        size=(12, 3.6))


@_plot
def estimator_variances(names, measured, err, exact):
    """One horizontal bar per gradient estimator: its ``measured`` variance (error bars ``err``) on a
    log axis, with the ``exact`` variance marked (chapter 12)."""
    fig, ax = _subplots(figsize=(7.2, 0.55 * len(names) + 1.2))
    y = np.arange(len(names))[::-1]
    ax.barh(y, _np(measured), xerr=_np(err), color=[f"C{i}" for i in range(len(names))], ecolor=GREY)
    ax.scatter(_np(exact), y, marker="|", s=400, color=GREY, zorder=3, label="closed form")
    ax.set_yticks(y, names, fontsize=9)
    ax.set_xscale("log")
    low = min(np.min(_np(measured)), np.min(_np(exact)))
    ax.set_xlim(left=10 ** np.floor(np.log10(0.5 * low)))  # bars start inside the axis
    ax.set_xlabel("variance of the gradient estimate (one episode)")
    ax.grid(True, axis="x")
    ax.legend(loc="lower right")
    fig.tight_layout()
    return fig


# Box colours of decision_tree: each holds dark or white text on a fill that reads on both pages.
_TREE_FILL = {"question": ("#e6e6e6", "#1a1a1a"), "PPO": ("#1f77b4", "#ffffff"),
              "SAC": ("#ff7f0e", "#1a1a1a"), "note": ("#e6e6e6", "#1a1a1a")}


@_plot
def decision_tree(nodes, edges, *, size=(7.6, 4.6)):
    """A decision tree drawn from boxes and arrows (chapter 12).

    ``nodes``: {name: (x, y, text, kind)} in axis units [0, 1], kind "question", "PPO", "SAC" or
    "note", which picks the box's fill; every text sits in a filled box, so it reads on the light
    page and on the dark one. ``edges``: [(parent, child, label)], an arrow from the bottom of the
    parent's box to the top of the child's, labelled beside its middle in mid grey.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig, ax = _subplots(figsize=size)
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    ax.axis("off")
    boxes = {}
    for name, (x, y, text, kind) in nodes.items():
        fill, ink = _TREE_FILL[kind]
        boxes[name] = ax.text(x, y, text, ha="center", va="center", fontsize=10, color=ink,
                              bbox={"boxstyle": "round,pad=0.45", "facecolor": fill, "edgecolor": GREY},
                              zorder=3)
    fig.tight_layout()
    canvas = FigureCanvasAgg(fig)
    canvas.draw()  # lays the boxes out, so their edges can be read
    renderer = canvas.get_renderer()
    to_data = ax.transData.inverted()

    def edge_y(name, top):  # the y of a box's top or bottom edge, in axis units
        (_, y0), (_, y1) = to_data.transform(boxes[name].get_bbox_patch().get_window_extent(renderer)
                                             .get_points())
        return max(y0, y1) if top else min(y0, y1)

    for parent, child, label in edges:
        x0, x1 = nodes[parent][0], nodes[child][0]
        y0, y1 = edge_y(parent, top=False), edge_y(child, top=True)
        ax.annotate("", xy=(x1, y1), xytext=(x0, y0), zorder=1,
                    arrowprops={"arrowstyle": "-|>", "color": GREY, "lw": 1.3, "shrinkA": 0, "shrinkB": 0})
        if label:
            side = -1 if x1 < x0 else 1
            ax.text((x0 + x1) / 2 + side * 0.03, (y0 + y1) / 2, label, ha="center", va="center",
                    fontsize=10, color=GREY, fontweight="bold", zorder=2)
    return fig
