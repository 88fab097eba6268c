"""Design studies: parameter sweeps and Monte Carlo over wheelset variants, on dask.

Pipeline: a study file (:mod:`.spec`: the base model, parameters as model-file key
paths, values, quantities) -> its variants (:mod:`.study`), each identified by the hash
of its model data -> one task a variant (:mod:`.evaluate`), serially or on a dask.distributed cluster
(:mod:`.run`) -> rows stored in chunks as they arrive (:mod:`.store`) -> sensitivity
table (:mod:`.summary`) and figures (:mod:`wheelset.plots.sweep`).
"""

from .evaluate import (VARIANT_FAILURES, Pulse, Quantities, VariantError, evaluate,
                       pulse_response, run_variant)
from .run import RunOptions, SweepOutcome, cluster_client, run_sweep
from .expressions import Expression
from .keypaths import locate
from .spec import load_study, parse_study
from .study import Parameter, Study, StudyError, Variant, model_hash, structure_hash
from .store import ResultStore
from .summary import Sensitivity, sensitivities

__all__ = ["Expression", "Parameter", "Pulse", "Quantities", "ResultStore", "RunOptions",
           "Sensitivity", "Study", "StudyError", "SweepOutcome", "VARIANT_FAILURES",
           "Variant", "VariantError", "cluster_client", "evaluate", "load_study", "locate",
           "model_hash", "parse_study", "pulse_response", "run_sweep", "run_variant",
           "sensitivities", "structure_hash"]
