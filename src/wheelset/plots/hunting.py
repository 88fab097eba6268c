"""Hunting figures: root locus over travel speed and the least damping coefficient."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..fileio import atomic_path  # noqa: E402
from ..vehicle.hunting import HuntingResult  # noqa: E402

_STYLE = {"flexible": ("tab:blue", "o", "-"), "rigid": ("tab:orange", "s", "--"),
          "reduced": ("tab:green", "^", ":")}


def hunting_figure(results: list[tuple[HuntingResult, ...]], path: str | Path,
                   title: str = "", frequency_limit_hz: float = 60.0,
                   left_alpha: float = -60.0) -> Path:
    """One column per conicity: the root locus (eigenvalues over speed, colour = speed;
    the hunting eigenvalue at the critical speed marked) and the least damping
    coefficient over speed, every variant of that conicity in both.

    Parameters
    ----------
    results : list of tuples of HuntingResult
        Per conicity, its variants (flexible, rigid, ...).
    path : str or Path
        PNG file.
    frequency_limit_hz : float
        Upper frequency of the root locus [Hz].
    left_alpha : float
        Left end of the root locus' real axis [1/s] (the creep forces give overdamped
        modes far to the left).
    """
    ncol = len(results)
    fig, axes = plt.subplots(2, ncol, figsize=(6.5 * ncol, 9), squeeze=False)
    for col, variants in enumerate(results):
        ax, axd = axes[0, col], axes[1, col]
        right = 1.0
        for res in variants:
            colour, marker, line = _STYLE.get(res.variant, ("k", "x", "-"))
            lam = res.eigenvalues
            speeds = np.broadcast_to(res.speeds[:, None], lam.shape)
            keep = np.isfinite(lam) & (lam.imag / (2 * np.pi) <= frequency_limit_hz)
            points = ax.scatter(lam.real[keep], lam.imag[keep] / (2 * np.pi), c=speeds[keep],
                                cmap="viridis", marker=marker, s=12, edgecolors=colour,
                                linewidths=0.6, label=res.variant)
            if keep.any():
                right = max(right, 1.2 * float(lam.real[keep].max()))
            axd.plot(res.speeds, res.least_damping, line, color=colour, label=res.variant)
            if res.hunting is not None:
                h = res.hunting
                ax.plot(h.eigenvalue.real, h.frequency_hz, marker="*", ms=14, color=colour,
                        mec="k", label=f"{res.variant}: hunting, {res.critical_speed:.1f} m/s, "
                                       f"{h.frequency_hz:.2f} Hz")
                axd.axvline(res.critical_speed, color=colour, ls=line, lw=0.8)
        fig.colorbar(points, ax=ax, label="travel speed V [m/s]")
        ax.axvline(0.0, color="0.3", lw=0.8)
        ax.set_xlim(left_alpha, right)
        ax.set_xlabel("alpha [1/s]")
        ax.set_ylabel("frequency [Hz]")
        ax.set_title(f"root locus, conicity {variants[0].conicity:g}")
        ax.legend(fontsize=8, loc="upper left")
        axd.axhline(0.0, color="0.3", lw=0.8)
        axd.set_xlabel("travel speed V [m/s]")
        axd.set_ylabel("least damping coefficient D [-]")
        axd.set_title("least stable mode")
        axd.legend(fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return Path(path)
