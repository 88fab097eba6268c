"""Figures of the closed loop: time histories of a co-simulation run beside the
monolithic reference, and the convergence of their difference with the step."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..fileio import atomic_path  # noqa: E402


def _save(fig, path: str | Path) -> Path:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120)
    plt.close(fig)
    return Path(path)


def _panel(ax, history, reference, names, scale, unit, title):
    for i, name in enumerate(names):
        color = f"C{i}"
        ax.plot(history.time, history[name] * scale, color=color, lw=1.0,
                label=name.replace(".", " "))
        if reference is not None:
            ax.plot(reference.time, reference[name] * scale, color="k", lw=0.6, ls="--")
    ax.set_ylabel(unit)
    ax.set_title(title, fontsize=10)
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=7, ncol=2, loc="upper right")


def time_histories_figure(history, reference=None, title: str = "", motion=None):
    """The figure of :func:`time_histories`, not saved: contact forces, journal forces,
    and either the wheel contact points' displacements or, given ``motion``
    (:func:`~.wheelset_motion`, the rolling contact), the wheelset's
    lateral displacement [mm] and yaw [mrad], one panel each.  Returns the figure."""
    from ..vehicle.coupling_study import COLUMN_GROUPS

    # the contact components' forces, or cut at the suspension the wheelset's own
    contact = list(filter(COLUMN_GROUPS["contact forces"], history.names))
    journal = list(filter(COLUMN_GROUPS["journal forces"], history.names))
    panels = [(history, contact, 1e-3, "kN", "contact forces on the wheels"),
              (history, journal, 1e-3, "kN", "forces on the axle from the axle boxes")]
    if motion is None:
        wheel = [n for n in history.names if n.startswith("wheelset.d_") and "_wheel_" in n]
        panels.append((history, wheel, 1e6, "um", "wheel contact-point displacements"))
    else:
        lateral, yaw = motion.names
        panels += [(motion, [lateral], 1e3, "mm", "lateral displacement of the wheelset "
                                                  "(mean of the journals)"),
                   (motion, [yaw], 1e3, "mrad", "yaw of the wheelset (journals' "
                                                "longitudinal displacements / span)")]
    panels = [p for p in panels if p[1]]
    fig, axes = plt.subplots(len(panels), 1, figsize=(9, 2.8 * len(panels)), sharex=True,
                             squeeze=False)
    for ax, (run, names, scale, unit, label) in zip(axes[:, 0], panels):
        _panel(ax, run, reference if run is history else None, names, scale, unit, label)
    axes[-1, 0].set_xlabel("time [s]")
    fig.suptitle(title + ("  (dashed: monolithic reference)" if reference is not None
                          else ""), fontsize=10)
    fig.tight_layout()
    return fig


def time_histories(history, reference, path: str | Path, title: str = "",
                   motion=None) -> Path:
    """Contact forces, journal forces and wheel displacements (or, given ``motion``, the
    wheelset's lateral displacement and yaw) of a run (solid) and of the monolithic
    reference (dashed, when given), one panel each (:func:`time_histories_figure`)."""
    return _save(time_histories_figure(history, reference, title, motion), path)


def convergence(steps, errors, order: float, path: str | Path) -> Path:
    """Difference co-simulation vs monolithic over the communication step (log-log),
    with the fitted slope."""
    steps, errors = np.asarray(steps, float), np.asarray(errors, float)
    fig, ax = plt.subplots(figsize=(5.5, 4.0))
    ax.loglog(steps, errors, "o-", label=f"observed, slope {order:.2f}")
    ref = errors[0] * (steps / steps[0])
    ax.loglog(steps, ref, "--", color="0.5", label="first order")
    ax.set_xlabel("communication step [s]")
    ax.set_ylabel("max relative difference")
    ax.grid(True, which="both", lw=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, path)
