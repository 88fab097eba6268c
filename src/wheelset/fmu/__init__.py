"""The wheelset FMU: an FMI 2.0 FMU of the reduced model, built by one of two backends.

One idea a module: :mod:`.options` (the build's choices and what every backend derives
from them: default step, admitted speeds, the checked speed table), :mod:`.description`
(the model description's units, descriptions and dependencies), the backends
:mod:`.pythonfmu_backend` (a Python slave) and :mod:`.native` (C, no Python at run time),
the choice between them (:mod:`.backend`), and the time-domain check of a built FMU
against the finite-element model (:mod:`.validation`, with the pole identification of
:mod:`.identify`).

The names a user builds with are importable from ``wheelset.fmu``.
"""

from ..exceptions import FmuBuildError
from .backend import BACKENDS, build
from .description import (BASE_UNITS, default_experiment, finish_tail, in_schema_order,
                          omega_bounds, output_dependencies, port_description,
                          variable_info)
from .options import (EXPERIMENT_STEPS, TABLE_GRID, FmuOptions, TableCheck, checked_table,
                      default_step, euler_limit, identifiers, reduce_for_fmu, speed_limit)
from .pythonfmu_backend import (MODEL_FILE, SLAVE_TEMPLATES, TABLE_FILE, build_fmu,
                                finish_model_description, interface, run_then_exit,
                                slave_source, slave_template)

__all__ = ["BACKENDS", "BASE_UNITS", "EXPERIMENT_STEPS", "FmuBuildError", "FmuOptions",
           "MODEL_FILE", "SLAVE_TEMPLATES", "TABLE_FILE", "TABLE_GRID", "TableCheck",
           "build", "build_fmu", "checked_table", "default_experiment", "default_step",
           "euler_limit", "finish_model_description", "finish_tail", "identifiers",
           "in_schema_order", "interface", "omega_bounds", "output_dependencies",
           "port_description", "reduce_for_fmu", "run_then_exit", "slave_source",
           "slave_template", "speed_limit", "variable_info"]
