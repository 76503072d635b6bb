"""Matplotlib figures of the studies and sweeps (``vbi study``, ``vbi sweep``), written as PNG.

They only read summaries (plain data): nothing here runs a simulation.
"""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import LogNorm  # noqa: E402

from .figures import save_figure  # noqa: E402

__all__ = ["ablation_bars", "atlas_heatmap", "atlas_curves", "sweep_figure", "condition_curves",
           "mismatch_curves", "benchmark_curves"]


def _positive(values):
    v = np.asarray(values, dtype=float)
    return np.where(np.isfinite(v) & (v > 0), v, np.nan)


def ablation_bars(table: list[dict], path) -> None:
    """Grouped bars: err2 [%] of every variant, one group per roughness class (log scale)."""
    classes = list(dict.fromkeys(r["class"] for r in table))
    variants = list(dict.fromkeys(r["variant"] for r in table))
    fig, ax = plt.subplots(figsize=(min(16, 4 + 0.35 * len(variants) * len(classes)), 4.8))
    width = 0.8 / len(variants)
    cmap = plt.get_cmap("tab10")
    for j, var in enumerate(variants):
        vals = [next((r["err2_mean_pct"] for r in table if r["class"] == c and r["variant"] == var),
                     math.nan) for c in classes]
        pos = np.arange(len(classes)) + (j - (len(variants) - 1) / 2) * width
        ax.bar(pos, _positive(vals), width, label=var, color=cmap(j % 10),
               edgecolor="black" if var in ("exact", "bilateral") else "none")
    ax.set_yscale("log")
    ax.set_xticks(np.arange(len(classes)))
    ax.set_xticklabels([f"class {c}" for c in classes])
    ax.set_ylabel("err2 [%] (mean over seeds)")
    ax.set_title("Ablation: err2 with each of the paper's simplifications applied alone", fontsize=10)
    ax.grid(axis="y", alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), title="applied",
              title_fontsize=8)
    fig.tight_layout()
    save_figure(fig, path)


def _labels(values):
    return [v if isinstance(v, str) else f"{v:.3g}" for v in values]


def atlas_heatmap(x_values, y_values, err2_pct, lift, x_label, y_label, title, path) -> None:
    """Two panels: err2 [%] (log colour, cells with lift-off outlined) and the lift-off fraction.

    ``err2_pct`` and ``lift`` have shape (len(y_values), len(x_values)).
    """
    err2_pct = np.asarray(err2_pct, dtype=float)
    lift = np.asarray(lift, dtype=float)
    fig, axes = plt.subplots(1, 2, figsize=(13, 5.2))
    finite = err2_pct[np.isfinite(err2_pct) & (err2_pct > 0)]
    norm = LogNorm(vmin=max(finite.min(), 1e-3), vmax=max(finite.max(), 1e-2)) if finite.size else None
    im = axes[0].imshow(_positive(err2_pct), origin="lower", aspect="auto", cmap="viridis", norm=norm)
    fig.colorbar(im, ax=axes[0], label="err2 [%]")
    for i in range(err2_pct.shape[0]):
        for j in range(err2_pct.shape[1]):
            v = err2_pct[i, j]
            text = "fail" if not np.isfinite(v) else (f"{v:.2g}" if v < 100 else f"{v:.0f}")
            axes[0].text(j, i, text, ha="center", va="center", fontsize=7,
                         color="white" if np.isfinite(v) and norm is not None and norm(v) < 0.5 else "black")
            if np.isfinite(lift[i, j]) and lift[i, j] > 0:
                axes[0].add_patch(plt.Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, ec="red", lw=1.5))
    axes[0].set_title(f"{title}: err2 (red outline: the wheel lifts off)", fontsize=10)
    top = max(0.01, float(np.nanmax(lift)) if np.isfinite(lift).any() else 0.01)
    im2 = axes[1].imshow(lift, origin="lower", aspect="auto", cmap="magma_r", vmin=0, vmax=top)
    fig.colorbar(im2, ax=axes[1], label="lift-off fraction of the time on the bridge")
    for i in range(lift.shape[0]):
        for j in range(lift.shape[1]):
            if np.isfinite(lift[i, j]) and lift[i, j] > 0:
                axes[1].text(j, i, f"{lift[i, j]:.3f}", ha="center", va="center", fontsize=7,
                             color="white" if lift[i, j] > 0.5 * top else "black")
    axes[1].set_title(f"{title}: lift-off (unilateral contact)", fontsize=10)
    for ax in axes:
        ax.set_xticks(range(len(x_values)))
        ax.set_xticklabels(_labels(x_values), rotation=45, fontsize=8)
        ax.set_yticks(range(len(y_values)))
        ax.set_yticklabels(_labels(y_values), fontsize=8)
        ax.set_xlabel(x_label)
        ax.set_ylabel(y_label)
    fig.tight_layout()
    save_figure(fig, path)


def atlas_curves(panels: list[dict], path) -> None:
    """One subplot per one-parameter panel: err2 [%] (log) and the lift-off fraction (right axis).

    Each panel is a dict with ``name``, ``x``, ``x_label`` and ``cells`` (dicts holding the x
    parameter, ``err2_mean_pct`` and ``lift_off_bridge``).
    """
    n = len(panels)
    cols = 2 if n > 1 else 1
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(6.4 * cols, 3.8 * rows), squeeze=False)
    for ax, p in zip(axes.ravel(), panels):
        x = np.array([c[p["x"]] for c in p["cells"]], dtype=float)
        e2 = _positive([c["err2_mean_pct"] for c in p["cells"]])
        lo = np.array([c["lift_off_bridge"] for c in p["cells"]], dtype=float)
        ax.plot(x, e2, "o-", color="tab:blue", label="err2")
        ax.set_yscale("log")
        if np.all(x > 0) and x.max() / x.min() > 20:
            ax.set_xscale("log")
        ax.set_xlabel(p["x_label"])
        ax.set_ylabel("err2 [%]", color="tab:blue")
        ax.grid(alpha=0.3, which="both")
        ax.set_title(p["name"], fontsize=10)
        twin = ax.twinx()
        twin.plot(x, lo, "s--", color="tab:red", ms=4, label="lift-off")
        twin.set_ylabel("lift-off fraction", color="tab:red")
        twin.set_ylim(bottom=0, top=max(0.01, 1.1 * float(np.nanmax(lo)) if np.isfinite(lo).any() else 0.01))
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    fig.suptitle("Atlas: one-parameter curves (class C, unilateral contact)", fontsize=11)
    fig.tight_layout()
    save_figure(fig, path)


def sweep_figure(groups: list[dict], varying: list[str], path) -> bool:
    """A custom sweep's err2 [%] against its one or two varying parameters.

    One varying parameter: err2 mean with its min-max range; two: a heatmap of the mean.
    Returns False (and writes nothing) for more than two.
    """
    if len(varying) == 1:
        key = varying[0]
        xs = [g[key] for g in groups]
        numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in xs)
        order = sorted(range(len(xs)), key=lambda i: xs[i]) if numeric else list(range(len(xs)))
        pos = [xs[i] for i in order] if numeric else list(range(len(xs)))
        mean = _positive([groups[i]["err2_mean_pct"] for i in order])
        lo = _positive([groups[i]["err2_min_pct"] for i in order])
        hi = _positive([groups[i]["err2_max_pct"] for i in order])
        fig, ax = plt.subplots(figsize=(8, 4.5))
        ax.fill_between(pos, lo, hi, color="tab:blue", alpha=0.2, label="min-max over runs")
        ax.plot(pos, mean, "o-", color="tab:blue", label="mean")
        if not numeric:
            ax.set_xticks(pos)
            ax.set_xticklabels(_labels([xs[i] for i in order]))
        ax.set_yscale("log")
        ax.set_xlabel(key)
        ax.set_ylabel("err2 [%]")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
        fig.tight_layout()
        save_figure(fig, path)
        return True
    if len(varying) == 2:
        xk, yk = varying
        xs = sorted({g[xk] for g in groups}, key=_sort_key)
        ys = sorted({g[yk] for g in groups}, key=_sort_key)
        err2 = np.full((len(ys), len(xs)), np.nan)
        lift = np.full((len(ys), len(xs)), np.nan)
        for g in groups:
            i, j = ys.index(g[yk]), xs.index(g[xk])
            err2[i, j], lift[i, j] = g["err2_mean_pct"], g["lift_off_bridge_mean"]
        atlas_heatmap(xs, ys, err2, lift, xk, yk, "sweep", path)
        return True
    return False


def _sort_key(v):
    return (0, v, "") if isinstance(v, (int, float)) else (1, 0, str(v))


def condition_curves(panels: dict, path) -> None:
    """One small panel per field condition: band err2 [%] (log) against the condition's value,
    a line per estimator and sensor noise (``scenarios.studies.conditions_summary``)."""
    names = list(panels)
    cols = min(3, len(names))
    rows = int(math.ceil(len(names) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.2 * rows), squeeze=False)
    styles = {"paper": "-", "robust": "--"}
    for ax, name in zip(axes.ravel(), names):
        p = panels[name]
        xs = p["x_values"]
        numeric = all(isinstance(x, (int, float)) and math.isfinite(x) for x in xs)
        pos = np.asarray(xs, dtype=float) if numeric else np.arange(len(xs))
        keys = sorted({(c["estimator"], c["noise_pct"]) for c in p["cells"]})
        for i, (est, noise) in enumerate(keys):
            vals = [next((c["err2_band_mean_pct"] for c in p["cells"] if c[p["x"]] == x
                          and c["estimator"] == est and c["noise_pct"] == noise), math.nan) for x in xs]
            ax.plot(pos, _positive(vals), styles.get(est, ":"), marker="o", ms=3,
                    color=plt.get_cmap("tab10")(i % 10), label=f"{est}, {noise:g} % noise")
        if not numeric:
            ax.set_xticks(pos)
            ax.set_xticklabels(_labels(xs), fontsize=7)
        ax.set_yscale("log")
        ax.set_title(name, fontsize=9)
        ax.set_xlabel(p["x_label"], fontsize=7)
        ax.set_ylabel("band err2 [%]", fontsize=7)
    _finish_grid(fig, axes, len(names), "Field conditions, each alone from the paper's case (class C)",
                 path, legend_fontsize=6)


def _finish_grid(fig, axes, used, title, path, legend_fontsize=7) -> None:
    """A grid of log-scale panels: grid and small ticks on the ``used`` ones, the rest blank,
    the legend of every panel's lines in the first, the title, saved to ``path``."""
    handles = {}
    for ax in axes.ravel()[:used]:
        ax.grid(alpha=0.3, which="both")
        ax.tick_params(labelsize=7)
        for h, label in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(label, h)
    for ax in axes.ravel()[used:]:
        ax.axis("off")
    axes.ravel()[0].legend(list(handles.values()), list(handles), fontsize=legend_fontsize)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    save_figure(fig, path)


def mismatch_curves(table, axes, path, estimators) -> None:
    """``vbi study mismatch``'s figure: band-limited and full-band err2 [%] of each estimator
    against each mismatch (one panel per axis, categorical axes as ticks)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    names = list(axes)
    fig = Figure(figsize=(3.6 * len(names), 6.4))
    FigureCanvasAgg(fig)
    grid = fig.subplots(2, len(names), squeeze=False)
    styles = {"robust": "tab:red", "paper": "tab:blue", "paper, trapezoidal": "tab:gray"}
    for j, axis in enumerate(names):
        values = axes[axis]["values"]
        pos = list(range(len(values))) if isinstance(values[0], str) else values
        for i, metric in enumerate(("err2_band_pct", "err2_pct")):
            ax = grid[i][j]
            for name in estimators:
                ys = [next((r[metric] for r in table if r["axis"] == axis and r["value"] == v
                            and r["estimator"] == name), float("nan")) for v in values]
                ax.plot(pos, ys, "o-", ms=3, lw=1.2, color=styles.get(name), label=name)
            ax.set_yscale("log")
            ax.grid(alpha=0.3)
            if isinstance(values[0], str):
                ax.set_xticks(pos)
                ax.set_xticklabels([v.replace(", ", ",\n") for v in values], fontsize=7)
            if i == 1:
                ax.set_xlabel(axes[axis]["label"], fontsize=8)
            if j == 0:
                ax.set_ylabel("band err2 [%]" if i == 0 else "full-band err2 [%]")
            if i == 0 and j == 0:
                ax.legend(fontsize=7)
    fig.suptitle("err2 against model mismatch (paper's case; each mismatch alone)", fontsize=10)
    fig.subplots_adjust(left=0.06, right=0.98, bottom=0.12, top=0.92, wspace=0.3, hspace=0.25)
    fig.savefig(path, dpi=100)


def benchmark_curves(cells, estimators, path) -> bool:
    """``vbi benchmark``'s figure: one panel per (engine, vehicle, mismatch), band err2 [%]
    (log) against the sensor noise, a line per estimator (the mean over the classes; the bar
    reaches the worst case), from ``scenarios.benchmark.summarize``'s cells. False (nothing
    written) when no estimate was scored."""
    panels = list(dict.fromkeys((c["engine"], c["vehicle_preset"], c["mismatch"]) for c in cells))
    if not any(c["err2_band_mean_pct"] is not None and math.isfinite(c["err2_band_mean_pct"]) for c in cells):
        return False
    cols = min(3, len(panels))
    rows = int(math.ceil(len(panels) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4.4 * cols, 3.4 * rows), squeeze=False)
    for ax, (eng, veh, mm) in zip(axes.ravel(), panels):
        mine = [c for c in cells if (c["engine"], c["vehicle_preset"], c["mismatch"]) == (eng, veh, mm)]
        noise = sorted({c["noise_pct"] for c in mine})
        for i, name in enumerate(estimators):
            mean, worst = [], []
            for nz in noise:
                sel = [c for c in mine if c["estimator"] == name and c["noise_pct"] == nz]
                # (a summary read back from JSON holds null where the table has NaN)
                m = [math.nan if c["err2_band_mean_pct"] is None else c["err2_band_mean_pct"] for c in sel]
                w = [math.nan if c["err2_band_worst_pct"] is None else c["err2_band_worst_pct"] for c in sel]
                ok = bool(m) and all(math.isfinite(v) for v in m)
                mean.append(float(np.mean(m)) if ok else math.nan)
                worst.append(float(np.max(w)) if ok else math.nan)
            mean, worst = _positive(mean), _positive(worst)
            if not np.isfinite(mean).any():
                continue
            color = plt.get_cmap("tab10")(i % 10)
            ax.errorbar(noise, mean, yerr=[np.zeros_like(mean), np.nan_to_num(worst - mean)],
                        fmt="o-", ms=3, lw=1.2, capsize=2, color=color, label=name)
        ax.set_yscale("log")
        ax.set_title(f"{veh}, mismatch {mm}" + (f" ({eng})" if eng != "reference" else ""), fontsize=9)
        ax.set_xlabel("sensor noise [% of RMS]", fontsize=8)
        ax.set_ylabel("band err2 [%] (mean, bar to worst)", fontsize=8)
    _finish_grid(fig, axes, len(panels), "Estimators on the same cases: band err2 (0.5-10 m) over "
                 "the span", path)
    return True
