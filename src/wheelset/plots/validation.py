"""Figures of the FMU's time-domain validation: poles in the complex plane, time
responses with fitted envelopes, pole errors per speed."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..fileio import atomic_path  # noqa: E402
from ..fmu.validation import ValidationReport  # noqa: E402

#: Outputs shown in the time-response figure (when the model has them).
SHOWN_OUTPUTS = ("d_left_wheel_y", "d_left_wheel_z", "phi_left_wheel", "F_left_bearing_z")


def _save(fig, path: str | Path) -> Path:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120)
    plt.close(fig)
    return Path(path)


def pole_map(report: ValidationReport, path: str | Path) -> Path:
    """Identified and FE poles in the complex plane (upper half), one panel a speed."""
    n = len(report.speeds)
    fig, axes = plt.subplots(1, n, figsize=(4.2 * n, 4.2), squeeze=False)
    for ax, s in zip(axes[0], report.speeds):
        band = np.pi * report.band
        ident = s.fit.poles[(s.fit.poles.imag >= 0) & (np.abs(s.fit.poles) < 1.2 * band)]
        fe = np.array([m.fe for m in s.matches])
        ax.plot(ident.real, ident.imag / (2 * np.pi), "x", color="tab:red", ms=8,
                label="identified from the FMU")
        ax.plot(fe.real, fe.imag / (2 * np.pi), "o", mfc="none", color="k", ms=9,
                label="full FE model")
        ax.axvline(0.0, color="0.6", lw=0.8)
        ax.axhline(report.band / 2, color="0.6", ls=":", lw=0.8)
        ax.set_title(f"omega = {s.speed:g} rad/s")
        ax.set_xlabel("alpha [1/s]")
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("f = beta / 2 pi [Hz]")
    axes[0, 0].legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, path)


def responses(report: ValidationReport, path: str | Path) -> Path:
    """Time responses of some outputs with the ERA fit's envelope, one row a speed."""
    names = [n for n in SHOWN_OUTPUTS if n in report.output_names] or \
        list(report.output_names[:4])
    cols = [report.output_names.index(n) for n in names]
    rows = len(report.speeds)
    fig, axes = plt.subplots(rows, len(cols), figsize=(3.6 * len(cols), 2.4 * rows),
                             squeeze=False, sharex=True)
    for r, s in enumerate(report.speeds):
        k = np.arange(len(s.time) - s.first_sample)
        t = s.time[s.first_sample:]
        envelope = s.fit.envelope(k)
        for c, j in enumerate(cols):
            ax = axes[r, c]
            ax.plot(s.time, s.outputs[:, j], lw=0.7, color="tab:blue")
            ax.plot(t, envelope[:, j], "--", color="tab:red", lw=1)
            ax.plot(t, -envelope[:, j], "--", color="tab:red", lw=1)
            unit = report.output_units[j]
            ax.set_title(f"{names[c]} [{unit}], omega = {s.speed:g}", fontsize=8)
            ax.tick_params(labelsize=7)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.tight_layout()
    return _save(fig, path)


def pole_errors(report: ValidationReport, path: str | Path) -> Path:
    """Relative frequency and decay-rate errors of every checked mode, with targets."""
    fig, (af, ad) = plt.subplots(1, 2, figsize=(10, 4))
    for s in report.speeds:
        f = [m.fe.imag / (2 * np.pi) for m in s.matches]
        af.semilogy(f, [max(m.frequency_error, 1e-16) for m in s.matches], "o",
                    label=f"omega = {s.speed:g}")
        ad.semilogy(f, [max(m.decay_error, 1e-16) for m in s.matches], "o")
    af.axhline(report.options.frequency_target, color="k", ls="--", lw=0.8, label="target")
    ad.axhline(report.options.decay_target, color="k", ls="--", lw=0.8)
    af.set_title("frequency, relative error")
    ad.set_title("decay / growth rate, relative error")
    for ax in (af, ad):
        ax.set_xlabel("FE frequency [Hz]")
        ax.grid(alpha=0.3)
    af.legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, path)
