"""Figures of registration parameter studies: mean PSR and mean error against a parameter,
one curve per dataset (thesis Section 6-3, Fig. 6-12)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


@dataclass(frozen=True)
class StudyCurve:
    """One dataset's means over a parameter's values: x (M,), psr (M,), error (M,)."""

    label: str
    x: np.ndarray
    psr: np.ndarray
    error: np.ndarray


def _save(fig, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_parameter_study(panels: Sequence[tuple[str, Sequence[StudyCurve], str]], x_label: str,
                         path: Path) -> Path:
    """One row per panel (title, curves, error axis label): PSR left, error right; the PSR
    maximum (green) and the error minimum (black) of every curve marked."""
    fig, axes = plt.subplots(len(panels), 2, figsize=(11, 3.4 * len(panels)),
                             layout="constrained", squeeze=False)
    for (title, study, error_label), (ax_psr, ax_err) in zip(panels, axes, strict=True):
        for i, c in enumerate(study):
            color = f"C{i}"
            ax_psr.plot(c.x, c.psr, "-o", ms=3, color=color, label=c.label)
            ax_err.plot(c.x, c.error, "-o", ms=3, color=color, label=c.label)
            k = int(np.argmax(c.psr))
            ax_psr.plot(c.x[k], c.psr[k], "o", ms=8, mfc="none", mec="tab:green", mew=2)
            ax_err.plot(c.x[k], c.error[k], "o", ms=8, mfc="none", mec="tab:green", mew=2)
            k = int(np.argmin(c.error))
            ax_err.plot(c.x[k], c.error[k], "x", ms=9, color="black", mew=2)
        ax_psr.set_ylabel("mean PSR")
        ax_err.set_ylabel(error_label)
        ax_psr.set_title(f"{title}: PSR (green: max)", fontsize=10)
        ax_err.set_title(f"{title}: error (green: at max PSR, x: min)", fontsize=10)
        for ax in (ax_psr, ax_err):
            ax.set_xlabel(x_label)
            if len(study[0].x) <= 10:
                ax.set_xticks(study[0].x)
            ax.grid(alpha=0.3)
        ax_psr.legend(fontsize=8)
    return _save(fig, path)


def plot_cutoff_search(curves: Sequence[StudyCurve],
                       flood: Sequence[tuple[float, float, float]] | None, error_label: str,
                       path: Path) -> Path:
    """PSR and error against a fixed Butterworth cut-off f_c (thesis Fig. 6-12).

    Green: the PSR-optimal f_c; red: the flood fill's (mean cut-off, mean PSR, mean error of
    the flood-fill setting, one per curve, or None); black x: the lowest error.
    """
    fig, (ax_psr, ax_err) = plt.subplots(1, 2, figsize=(11, 4), layout="constrained")
    for i, c in enumerate(curves):
        color = f"C{i}"
        ax_psr.plot(c.x, c.psr, "-", color=color, label=c.label)
        ax_err.plot(c.x, c.error, "-", color=color, label=c.label)
        k = int(np.argmax(c.psr))
        ax_psr.plot(c.x[k], c.psr[k], "o", ms=7, color="tab:green")
        ax_err.plot(c.x[k], c.error[k], "o", ms=7, color="tab:green")
        k = int(np.argmin(c.error))
        ax_err.plot(c.x[k], c.error[k], "x", ms=9, color="black", mew=2)
        if flood is not None:
            fc, psr, err = flood[i]
            ax_psr.plot(fc, psr, "o", ms=7, color="tab:red")
            ax_err.plot(fc, err, "o", ms=7, color="tab:red")
    # The smallest cut-offs blur the peak away (errors of many pixels): keep the axis on
    # the range where the settings differ.
    ax_err.set_ylim(0.0, 3.0 * max(float(np.median(c.error)) for c in curves))
    ax_psr.set_ylabel("mean PSR")
    ax_err.set_ylabel(error_label)
    ax_psr.set_title("PSR vs f_c (green: optimum, red: flood fill)")
    ax_err.set_title("error vs f_c (green: PSR optimum, red: flood fill, x: min)")
    for ax in (ax_psr, ax_err):
        ax.set_xlabel("Butterworth cut-off f_c [cycles/px]")
        ax.grid(alpha=0.3)
    ax_psr.legend(fontsize=8)
    return _save(fig, path)
