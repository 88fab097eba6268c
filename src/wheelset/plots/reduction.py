"""Figures of the truncation-error report: eigenvalue errors and frequency responses."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..fileio import atomic_path  # noqa: E402
from ..reduction import ErrorReport  # noqa: E402
from ..reduction.statespace import ReducedModel  # noqa: E402

#: (input, output) suffixes of the pairs plotted, for the first wheel and bearing.
MAIN_PAIRS = (("z", "d_{w}_z"), ("x", "phi_{w}"), ("y", "d_{w}_y"), ("z", "F_{b}_z"))


def _save(fig, path: Path) -> Path:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return path


def eigenvalue_errors(report: ErrorReport, path: str | Path) -> Path:
    """Frequency and decay-rate errors of every compared mode over its frequency, one
    marker colour per speed, the target and ``fmax/2`` marked."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    for speed in report.speeds:
        rows = [m for m in report.modes if m.speed == speed]
        f = [m.full.imag / (2 * np.pi) for m in rows]
        for ax, values in zip(axes, ([m.frequency_error for m in rows],
                                     [m.decay_error for m in rows])):
            ax.semilogy(f, np.maximum(values, 1e-16), "o", ms=4, label=f"{speed:g} rad/s")
    for ax, title in zip(axes, ("frequency error", "decay-rate error")):
        ax.axhline(report.options.eigen_target, color="r", lw=1, label="target")
        ax.axvline(report.band / 2, color="0.5", ls="--", lw=1, label="fmax/2")
        ax.set_xlabel("full-model frequency [Hz]")
        ax.set_title(title)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("relative error")
    axes[1].legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, Path(path))


def frequency_responses(report: ErrorReport, reduced: ReducedModel, path: str | Path) -> Path:
    """Magnitude of the main pairs, full (line) and reduced (dots), at the lowest and the
    highest report speed, with the error relative to the pair's peak below."""
    wheel = reduced.input_names[0].rsplit("_", 1)[0][2:]
    bearing = next((n.rsplit("_", 1)[0][2:] for n in reduced.output_names
                    if n.startswith("F_")), None)
    pairs = [(f"F_{wheel}_{i}", o.format(w=wheel, b=bearing)) for i, o in MAIN_PAIRS
             if bearing is not None or "{b}" not in o]
    fig, axes = plt.subplots(2, len(pairs), figsize=(4 * len(pairs), 6.5), sharex=True,
                             gridspec_kw={"height_ratios": [3, 1.3]})
    for k, (inp, out) in enumerate(pairs):
        i, j = reduced.output_index(out), reduced.input_index(inp)
        for s in (0, len(report.speeds) - 1):
            f = report.frequencies_hz[s]
            hf, hr = report.response_full[s][:, i, j], report.response_reduced[s][:, i, j]
            line, = axes[0, k].semilogy(f, np.abs(hf), lw=1.2,
                                        label=f"full, {report.speeds[s]:g} rad/s")
            axes[0, k].semilogy(f[::8], np.abs(hr[::8]), ".", color=line.get_color(),
                                label="reduced")
            peak = np.abs(hf).max()
            axes[1, k].semilogy(f, np.maximum(np.abs(hr - hf) / peak, 1e-17),
                                color=line.get_color(), lw=1)
        axes[0, k].set_title(f"{out} / {inp}", fontsize=9)
        axes[1, k].axhline(report.options.frf_target, color="r", lw=1)
        axes[1, k].set_xlabel("frequency [Hz]")
        for ax in axes[:, k]:
            ax.grid(True, which="both", alpha=0.3)
    axes[0, 0].set_ylabel("|H| [SI units]")
    axes[1, 0].set_ylabel("error / peak")
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    return _save(fig, Path(path))


def report_figures(report: ErrorReport, reduced: ReducedModel, prefix: str | Path) -> list[Path]:
    """Every figure of the report, named ``{prefix}_eigenvalues.png`` and
    ``{prefix}_responses.png``."""
    prefix = str(prefix)
    return [eigenvalue_errors(report, f"{prefix}_eigenvalues.png"),
            frequency_responses(report, reduced, f"{prefix}_responses.png")]
