"""Campbell diagram and mode-shape figures (the paper's Fig. 4 and Fig. 5)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

from ..fe.assembly import Mesh  # noqa: E402
from ..fe.campbell import Campbell, CriticalSpeed  # noqa: E402
from ..fe.eigen import ModeSet  # noqa: E402
from ..fe.elements import PHI, U, V, W  # noqa: E402
from ..fileio import atomic_path  # noqa: E402

_KIND_COLOURS = {"forward": "tab:blue", "backward": "tab:orange", "torsional": "tab:green",
                 "axial": "tab:purple", "rigid": "0.5", "mixed": "tab:brown"}


def campbell_diagram(campbell: Campbell, critical: tuple[CriticalSpeed, ...],
                     threshold: float | None, path: str | Path, title: str = "") -> Path:
    """Frequencies over speed: forward solid, backward dashed, unstable points marked
    red, the 1x line, critical speeds and the stability threshold annotated."""
    fig, (ax, axd) = plt.subplots(2, 1, figsize=(10.5, 8), sharex=True,
                                  gridspec_kw={"height_ratios": [3, 1.4]})
    w = campbell.speeds
    f = campbell.frequency_hz
    unstable_label = "unstable (alpha > 0)"
    for j, kind in enumerate(campbell.kinds):
        if kind == "rigid":
            continue
        style = "--" if kind == "backward" else "-"
        colour = _KIND_COLOURS.get(kind, "k")
        ax.plot(w, f[:, j], style, color=colour, lw=1.6,
                label=kind if kind not in ax.get_legend_handles_labels()[1] else None)
        axd.plot(w, campbell.damping_ratio[:, j], style, color=colour, lw=1.2)
        bad = campbell.eigenvalues[:, j].real > 0
        if bad.any():
            ax.plot(w[bad], f[bad, j], "o", ms=3, color="red",
                    label=unstable_label if unstable_label not in
                    ax.get_legend_handles_labels()[1] else None)
    ax.plot(w, w / (2 * np.pi), ":", color="k", lw=1.2, label="1x speed")
    for c in critical:
        ax.plot(c.speed, c.frequency_hz, "kD", ms=6)
        ax.annotate(f"{c.kind[0].upper()} {c.speed:.0f} rad/s\n({c.speed * 30 / np.pi:.0f} rpm)",
                    (c.speed, c.frequency_hz), textcoords="offset points", xytext=(6, -22),
                    fontsize=8)
    if threshold is not None:
        for a in (ax, axd):
            a.axvline(threshold, color="red", lw=1.0, alpha=0.7)
        ax.text(threshold, ax.get_ylim()[1] * 0.97, f" stability threshold\n {threshold:.1f} rad/s",
                color="red", va="top", fontsize=8)
    ax.set_ylabel("frequency [Hz]")
    ax.set_ylim(bottom=0)
    ax.set_title(title or f"Campbell diagram ({campbell.frame} frame, damping: "
                          f"{campbell.damping})")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)  # off the curves
    axd.axhline(0.0, color="k", lw=0.8)
    axd.set_ylabel("damping coefficient D [-]")
    axd.set_xlabel("spin speed W [rad/s]")
    axd.grid(alpha=0.3)
    fig.tight_layout()
    return _save(fig, path)


def mode_shapes(found: ModeSet, mesh: Mesh, disks, bearings, path: str | Path,
                title: str = "") -> Path:
    """Deflection along the axle in both planes, torsion and axial components of each
    mode, wheels and bearings marked, each mode's frequency, damping and kind above it.

    Shapes are complex; each is drawn at the phase where its largest entry is real
    (solid: real part, thin: imaginary part, a quarter period later), translations in
    units of the largest translation (of the largest torsion angle for a torsional or
    rigid mode); parts below 1e-3 of that are left out.
    """
    n = len(found)
    cols = 2 if n > 1 else 1
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(6.5 * cols, 2.6 * rows), squeeze=False,
                             sharex=True)
    x = mesh.nodes
    for j, ax in enumerate(axes.ravel()):
        if j >= n:
            ax.set_visible(False)
            continue
        shape = found.shapes[:, j].reshape(len(x), 6)
        # One scale for the whole mode: its largest torsion angle for a torsional or
        # rigid mode, its largest translation otherwise; small parts then stay small.
        spin = found.kinds[j] in ("torsional", "rigid")
        ref = np.abs(shape[:, [PHI]] if spin else shape[:, [U, V, W]]).max() or 1.0
        for dof, label, colour in ((V, "v (y)", "tab:blue"), (W, "w (z)", "tab:orange"),
                                   (U, "u (axial)", "tab:purple"),
                                   (PHI, "phi (torsion)", "tab:green")):
            part = shape[:, dof] / ref
            if np.abs(part).max() < 1e-3:
                continue
            ax.plot(x, part.real, color=colour, lw=1.5, label=label)
            ax.plot(x, part.imag, color=colour, lw=0.6, alpha=0.7)
        for d in disks:
            ax.axvline(d.position, color="k", lw=2.5, alpha=0.25)
        for b in bearings:
            ax.plot(b.position, 0.0, "k^", ms=8)
        ax.set_title(f"mode {j + 1}: {found.frequency_hz[j]:.2f} Hz, "
                     f"D = {found.damping_ratio[j]:.4f}, {found.kinds[j]}", fontsize=9)
        ax.axhline(0.0, color="k", lw=0.5)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
        ax.set_ylabel("torsion / largest torsion [-]" if spin
                      else "displacement / largest translation [-]", fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("x along the axle [m]")
    key = [Line2D([], [], color="k", lw=1.5,
                  label="thick: real part, at the phase of the largest entry"),
           Line2D([], [], color="k", lw=0.6, alpha=0.7,
                  label="thin: imaginary part, a quarter period later"),
           Line2D([], [], color="k", lw=2.5, alpha=0.25, label="bar: wheel (rigid disk)"),
           Line2D([], [], color="k", marker="^", ls="", ms=8, label="triangle: bearing")]
    fig.legend(handles=key, loc="lower center", ncol=4, fontsize=8, frameon=False)
    fig.suptitle(title or f"Mode shapes at W = {found.speed:g} rad/s ({found.frame} frame)")
    fig.tight_layout(rect=(0, 0.5 / (2.6 * rows), 1, 1))
    return _save(fig, path)


def _save(fig, path: str | Path) -> Path:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return Path(path)
