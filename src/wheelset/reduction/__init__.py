"""Modal reduction of the wheelset to a speed-affine state-space model, and its measured
truncation error.

One idea a module: :mod:`.basis` (the Ritz basis), :mod:`.projection` (the reduced
model, the full model's reference responses, the stability thresholds) and
:mod:`.report` (the truncation-error report).  Everything public is importable from
``wheelset.reduction``.

Method: the Ritz basis of :mod:`.basis` (rigid-body modes, normal modes below ``fmax``,
static correction with inertia relief, augmentation vectors), onto which
:func:`.projection.project` projects the fixed-frame equation
``M q'' + (W*G + B_rot + B_stat + C_b) q' + (K - W*B_rot*R) q = f``, giving
``A(W) = A0 + W*A1`` (:func:`wheelset.reduction.statespace.speed_affine`).

The reduced model computes elastic deformation only: its coordinates are M-orthogonal
to the rigid-body modes.  The full-model reference for the frequency responses is the
same: the full FE model loaded with ``P f``, its rigid-body modes held by a shift
``s*M Phi_r Phi_r^T M`` that does not change an elastic solution.  That is exact while
the rigid modes decouple from the elastic ones, which holds for stiffness-proportional
damping; mass-proportional damping (``a > 0``) also damps the rigid spin, a coupling the
reduced model drops.
"""

from .basis import (PLANES, ElasticStatics, ReductionOptions, RitzBasis, normal_modes,
                    rigid_body_modes, ritz_basis)
from .projection import (Reduction, full_frequency_response, full_stability_scan,
                         full_static_gain, project, reduce_model, reduced_stability_scan,
                         reduced_stability_threshold, reduced_static_gain)
from .report import (ErrorReport, ModeError, ReportOptions, basis_options, compare_modes,
                     finish, gain_error, pair_errors, truncation_error)

__all__ = ["PLANES", "ElasticStatics", "ErrorReport", "ModeError", "Reduction",
           "ReductionOptions", "ReportOptions", "RitzBasis", "basis_options",
           "compare_modes", "finish", "full_frequency_response", "full_stability_scan",
           "full_static_gain", "gain_error", "normal_modes", "pair_errors", "project",
           "reduce_model", "reduced_stability_scan", "reduced_stability_threshold",
           "reduced_static_gain",
           "rigid_body_modes", "ritz_basis", "truncation_error"]
