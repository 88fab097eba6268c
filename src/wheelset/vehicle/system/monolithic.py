"""The monolithic finite-element reference of a closed loop, as a run's history."""

from __future__ import annotations

import numpy as np

from .. import coupled
from .description import WHEELSET, SystemDescription, recorded_outputs
from .run import History


def monolithic_history(desc: SystemDescription, times: np.ndarray) -> History:
    """The monolithic finite-element reference at ``times`` with the same column names
    as a run (:func:`~.recorded_outputs`)."""
    closed = coupled.close_loop(coupled.free_wheelset(desc.model, desc.omega), desc.loop)
    grid = np.concatenate([[0.0], np.asarray(times, float)])
    y = coupled.response(closed, grid)[1:]
    names = closed.system.output_names
    columns, out_names = [], []
    for element, outputs in recorded_outputs(desc).items():
        for n in outputs:
            if element == WHEELSET:
                key = n
            elif n in ("r_y", "r_z"):
                continue
            else:
                wheel_or_bearing = element.split("_", 1)[1]
                key = f"{wheel_or_bearing}.{n}"
            columns.append(y[:, names.index(key)])
            out_names.append(f"{element}.{n}")
    return History(np.asarray(times, float), tuple(out_names), np.column_stack(columns))
