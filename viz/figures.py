"""Matplotlib figures of the paper (Figs. 4-6 and 8-10), written atomically as PNG."""

from __future__ import annotations

import io

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["save_figure", "generated_profiles", "detected_profiles"]


def save_figure(fig, path) -> None:
    """Save ``fig`` as PNG through a temporary file (never half a file) and close it."""
    from scenarios.files import atomic_write
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write(path, buf.getvalue())


def generated_profiles(profiles: dict, path) -> None:
    """Paper Figs. 4-6: the generated profiles, one panel per class.

    Parameters
    ----------
    profiles : dict
        class -> (x [m], R [m]) over the bridge.
    """
    fig, axes = plt.subplots(len(profiles), 1, figsize=(8, 2.4 * len(profiles)), squeeze=False)
    for ax, (cls, (x, r)) in zip(axes[:, 0], profiles.items()):
        ax.plot(x, 1e3 * np.asarray(r), lw=0.8, color="tab:blue")
        ax.set_title(f"Generated surface roughness (class {cls})", fontsize=10)
        ax.set_ylabel("R [mm]")
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("position on the bridge x [m]")
    fig.tight_layout()
    save_figure(fig, path)


def detected_profiles(results: dict, engine: str, path) -> None:
    """Paper Figs. 8-10: detected against generated roughness, one panel per class.

    Parameters
    ----------
    results : dict
        class -> (x [m], true R [m], estimated R [m], err2 [fraction]) over the bridge.
    """
    fig, axes = plt.subplots(len(results), 1, figsize=(8, 2.6 * len(results)), squeeze=False)
    for ax, (cls, (x, true, est, e2)) in zip(axes[:, 0], results.items()):
        ax.plot(x, 1e3 * np.asarray(true), lw=1.4, color="0.6", label="generated")
        ax.plot(x, 1e3 * np.asarray(est), lw=0.8, ls="--", color="tab:red", label="detected")
        ax.plot(x, 1e3 * (np.asarray(est) - np.asarray(true)), lw=0.8, color="tab:green",
                label="detected - generated")
        ax.set_title(f"Surface roughness detection, class {cls} ({engine}; err2 = {100 * e2:.2f} %)",
                     fontsize=10)
        ax.set_ylabel("R [mm]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
    axes[-1, 0].set_xlabel("position on the bridge x [m]")
    fig.tight_layout()
    save_figure(fig, path)
