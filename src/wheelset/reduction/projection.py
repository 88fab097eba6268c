"""Projection of the fixed-frame equation onto the Ritz basis, the full model's
reference responses and the stability thresholds of both.

The fixed-frame equation ``M q'' + (W*G + B_rot + B_stat + C_b) q' + (K - W*B_rot*R) q = f``
projected onto ``T`` gives ``A(W) = A0 + W*A1`` (:func:`wheelset.reduction.statespace.speed_affine`).

The reduced model computes elastic deformation only: its coordinates are M-orthogonal
to the rigid-body modes.  The full-model reference for the frequency responses is the
same: the full FE model loaded with ``P f``, its rigid-body modes held by a shift
``s*M Phi_r Phi_r^T M`` that does not change an elastic solution.  That is exact while
the rigid modes decouple from the elastic ones, which holds for stiffness-proportional
damping; mass-proportional damping (``a > 0``) also damps the rigid spin, a coupling the
reduced model drops.
"""

from __future__ import annotations

import datetime
import math
from dataclasses import asdict, dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .. import __version__
from ..fe.assembly import Matrices, assemble, damping_spec, system_at
from ..fe.campbell import ScanOptions, StabilityScan, scan_stability, threshold_scan
from ..fe.eigen import EigenOptions
from ..fe.model import Model
from ..fe.ports import Ports, build_ports
from .statespace import ReducedModel
from ..threads import limited_blas
from .basis import ElasticStatics, ReductionOptions, RitzBasis, ritz_basis


@dataclass(frozen=True)
class Reduction:
    """A reduced model with the FE data it came from (for the error report)."""

    reduced: ReducedModel
    basis: RitzBasis
    ports: Ports
    matrices: Matrices
    model: Model


def project(matrices: Matrices, ports: Ports, basis: RitzBasis, model: Model,
            metadata: dict | None = None) -> ReducedModel:
    """Project the fixed-frame equation onto ``basis``: the reduced state-space model
    with the model file's damping (coefficients and frame).

    ``stability_threshold`` is left nan and ``report_speeds`` empty; :func:`reduce_model`
    fills them in.
    """
    T = basis.vectors

    def p(A) -> np.ndarray:
        return T.T @ (A @ T)

    R = matrices.R
    d = model.damping
    second = dict(mass=p(matrices.M), stiffness=p(matrices.K), gyroscopic=p(matrices.G),
                  bearing_damping=p(matrices.C_bearing), shaft_mass=p(matrices.M_shaft),
                  shaft_stiffness=p(matrices.K_shaft),
                  shaft_mass_rotation=p(matrices.M_shaft @ R),
                  shaft_stiffness_rotation=p(matrices.K_shaft @ R))
    second = {k: 0.5 * (v + v.T) if k in ("mass", "stiffness", "shaft_mass",
                                          "shaft_stiffness", "bearing_damping") else v
              for k, v in second.items()}
    k = T.shape[1]
    load = sla.cho_solve(sla.cho_factor(second["mass"]), T.T @ ports.input_map)
    reduced = ReducedModel(
        A0=np.zeros((2 * k, 2 * k)), A1=np.zeros((2 * k, 2 * k)),
        B=np.vstack([np.zeros_like(load), load]),
        C=np.hstack([ports.displacement_map @ T, ports.velocity_map @ T]),
        D=np.zeros((len(ports.output_names), len(ports.input_names))),
        input_names=ports.input_names, input_units=ports.input_units,
        output_names=ports.output_names, output_units=ports.output_units,
        speed_max=model.speed_max, stability_threshold=math.nan,
        damping_mass_coefficient=d.mass_coefficient,
        damping_stiffness_coefficient=d.stiffness_coefficient, damping_frame=d.frame,
        metadata=dict(metadata or {}), **second)
    return reduced.with_damping(d.mass_coefficient, d.stiffness_coefficient)


@limited_blas
def reduce_model(model: Model, options: ReductionOptions = ReductionOptions(),
                 matrices: Matrices | None = None) -> Reduction:
    """Reduce a model (without the error report; see :func:`~.truncation_error`).

    Examples
    --------
    >>> from wheelset.fe.model import load_model
    >>> r = reduce_model(load_model("models/ru1sh_wheelset.toml"))   # doctest: +SKIP
    >>> r.reduced.A(300.0).shape                                       # doctest: +SKIP
    (32, 32)
    """
    if matrices is None:
        matrices = assemble(model, supports=options.supports)
    elif matrices.supports != options.supports:
        raise ValueError(f"matrices: assembled for {matrices.supports!r} supports, the "
                         f"reduction asks for {options.supports!r}")
    ports = build_ports(model, matrices.mesh, options.supports)
    basis = ritz_basis(matrices, ports, options)
    metadata = {
        # The variant is part of the name: it names the FMU and its model identifier.
        "model_name": model.name if options.supports == "ground" else f"{model.name}_free",
        "model_sha256": model.sha256, "model_source": model.source,
        "package_version": __version__, "reduction_options": asdict(options),
        "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "n_modes": basis.n_modes, "n_static": basis.n_static,
        "n_augmented": basis.n_augmented,
        "n_rigid_body_modes_removed": int(basis.rigid.shape[1]),
        "n_rigid_carried": basis.n_carried, "supports": options.supports,
        "fmax_hz": basis.fmax, "n_dof_full": matrices.n_dof,
        "state": "x = [eta, eta'], q = T eta (Ritz coordinates)",
    }
    reduced = project(matrices, ports, basis, model, metadata)
    return Reduction(reduced=reduced, basis=basis, ports=ports, matrices=matrices, model=model)


def full_frequency_response(reduction: Reduction, speed: float, frequencies_hz) -> np.ndarray:
    """Elastic frequency response of the full FE model at ``speed`` [rad/s] and
    ``frequencies_hz`` [Hz], shape ``(n_freq, p, m)``, the counterpart of
    :meth:`~.ReducedModel.frequency_response`: inertia-relieved loads, rigid-body modes
    held (module docstring)."""
    matrices, ports = reduction.matrices, reduction.ports
    system = system_at(matrices, speed, damping_spec(reduction.model))
    statics = ElasticStatics(matrices, reduction.basis.rigid)
    K = system.K + sp.csr_matrix(statics.shift)
    loads = statics.relieve(ports.input_map)
    out = []
    for f in np.asarray(frequencies_hz, dtype=float):
        w = 2.0 * np.pi * f
        q = spla.splu((K + 1j * w * system.C - w * w * system.M).tocsc()).solve(
            loads.astype(complex))
        out.append((ports.displacement_map + 1j * w * ports.velocity_map) @ q)
    return np.array(out)


def full_static_gain(reduction: Reduction) -> np.ndarray:
    """Elastic static gain of the full FE model at rest, shape ``(p, m)``: every
    rigid-body mode relieved (with free supports the carried ones too)."""
    statics = ElasticStatics(reduction.matrices, reduction.basis.all_rigid)
    return reduction.ports.displacement_map @ statics.solve(reduction.ports.input_map)


def reduced_static_gain(reduction: Reduction) -> np.ndarray:
    """Elastic static gain of the reduced model at rest, shape ``(p, m)``: the
    counterpart of :func:`full_static_gain`.  With free supports the carried rigid-body
    coordinates are relieved (their loads balanced by inertia) and held."""
    reduced, r = reduction.reduced, reduction.basis.n_carried
    if r == 0:
        return reduced.static_gain()
    k = reduced.n_states // 2
    load = reduced.B[k:]  # M = I in Ritz coordinates
    stiffness = reduced.stiffness[r:, r:]
    eta = np.zeros((k, load.shape[1]))
    eta[r:] = np.linalg.solve(stiffness, load[r:])
    return reduced.C[:, :k] @ eta


def reduced_stability_scan(reduced: ReducedModel, speed_max: float,
                           options: ScanOptions = ScanOptions(),
                           progress: bool = False) -> StabilityScan:
    """Stability scan of a reduced model: the lowest speed where some eigenvalue of
    ``A(W)`` (less the zeros of carried rigid-body coordinates,
    :meth:`~.ReducedModel.elastic_eigenvalues`) grows (:func:`~.scan_stability`)."""
    return scan_stability(reduced.elastic_eigenvalues, speed_max, options, progress)


def reduced_stability_threshold(reduced: ReducedModel, speed_max: float,
                                options: ScanOptions = ScanOptions(),
                                progress: bool = False) -> float | None:
    """:func:`reduced_stability_scan`'s threshold [rad/s]; None up to ``speed_max``."""
    return reduced_stability_scan(reduced, speed_max, options, progress).threshold


def full_stability_scan(reduction: Reduction, speed_max: float,
                        options: ScanOptions = ScanOptions(),
                        eigen: EigenOptions = EigenOptions()) -> StabilityScan | None:
    """Stability scan of the full FE model over the modes of the band
    (:func:`wheelset.fe.campbell.threshold_scan`)."""
    count = reduction.basis.n_modes + reduction.basis.all_rigid.shape[1] + 4
    return threshold_scan(reduction.matrices, damping_spec(reduction.model), speed_max,
                          count, eigen, options)
