"""Time-domain validation of a wheelset FMU against the full finite-element model.

At each validation speed (0, ``speed_max/2``, ``speed_max``, and midway between the
stability threshold and ``speed_max`` when the threshold lies in the range) the FMU is
simulated by ``fmpy.simulate_fmu`` with the speed held and a short rectangular force
pulse on every wheel input (different amplitudes and signs, so that symmetric and
antisymmetric modes, both planes and torsion are all excited).  The poles are identified
from the outputs alone by ERA over all outputs together (:mod:`wheelset.fmu.identify`), on
the free response that starts ``settle`` after the pulse, and matched to the full FE
eigenvalues at that speed, one to one (:func:`wheelset.fe.eigen.match_eigenvalues`: no
identified pole stands for two FE modes).  Targets, for every elastic FE mode below
``fmax/2`` that the pulse excites: frequency within ``frequency_target`` relative,
decay (or growth) rate within ``decay_target`` relative.  Whether a mode is excited is
predicted, not read off the identification: its share of the free response in the
reduced model (:func:`predicted_amplitudes`), on the same scale as ERA's amplitudes.  An
excited mode that the identification does not find fails.

Above the stability threshold the forward whirl grows; its growth rate is identified and
checked like any decay rate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

from ..fe.assembly import assemble, damping_spec, system_at
from ..fe.eigen import EigenOptions, match_eigenvalues, modes
from ..fe.model import Model
from ..reduction.statespace import ReducedModel
from ..threads import limited_blas
from .identify import EraOptions, IdentifiedPoles, era


@dataclass(frozen=True)
class ValidationOptions:
    """Numerical choices of the validation.

    Attributes
    ----------
    duration : float
        Simulated time per speed [s].
    sample_interval : float
        Communication step and sample interval [s]; its Nyquist frequency must lie above
        every retained oscillating mode.
    pulse_duration : float
        Length of the rectangular force pulse [s].
    pulse_force : float
        Its largest amplitude [N].
    settle : float
        Time from the end of the pulse to the first sample used [s], so that the
        strongly damped high modes have died out.
    frequency_target, decay_target : float
        Relative error targets.
    observable : float
        Predicted relative amplitude below which a mode counts as not excited.
    degenerate : float
        FE eigenvalues closer than this (relative) are one degenerate eigenvalue.
    era : EraOptions
    eigen : EigenOptions
    """

    duration: float = 0.3
    sample_interval: float = 1e-4
    pulse_duration: float = 1e-3
    pulse_force: float = 1e4
    settle: float = 4e-3
    frequency_target: float = 1e-3
    decay_target: float = 1e-2
    observable: float = 1e-6
    degenerate: float = 1e-7
    era: EraOptions = EraOptions()
    eigen: EigenOptions = EigenOptions()


@dataclass(frozen=True)
class PoleMatch:
    """One FE mode and the identified pole matched to it."""

    fe: complex  #: full FE eigenvalue [1/s, rad/s]
    identified: complex  #: its identified pole [1/s, rad/s] (nan: none left to match)
    kind: str  #: FE mode kind
    excitation: float  #: predicted relative amplitude (:func:`predicted_amplitudes`)
    amplitude: float  #: identified relative amplitude (nan: no pole)
    #: ``|beta_id - beta_fe| / beta_fe``, ``/ |lambda_fe|`` for a real ``lambda_fe``
    #: (inf: no pole)
    frequency_error: float
    decay_error: float  #: ``|alpha_id - alpha_fe| / |alpha_fe|`` (inf: no pole)
    checked: bool  #: excited, so held to the targets
    passed: bool


@dataclass(frozen=True)
class SpeedValidation:
    """The validation at one speed, with its time response for the plots."""

    speed: float  #: [rad/s]
    matches: tuple[PoleMatch, ...]
    fit: IdentifiedPoles
    time: np.ndarray = field(repr=False)  #: [s]
    outputs: np.ndarray = field(repr=False)  #: shape (N, p), the FMU's outputs
    first_sample: int = 0  #: index of the first sample given to ERA

    @property
    def passed(self) -> bool:
        return all(m.passed for m in self.matches)


@dataclass(frozen=True)
class ValidationReport:
    """Every speed's validation and the targets."""

    speeds: tuple[SpeedValidation, ...]
    output_names: tuple[str, ...]
    output_units: tuple[str, ...]
    band: float  #: fmax of the reduction [Hz]; modes below band/2 are checked
    threshold: float  #: stability threshold of the FMU's model [rad/s] (nan: none)
    options: ValidationOptions

    @property
    def passed(self) -> bool:
        return all(s.passed for s in self.speeds)

    @property
    def failures(self) -> list[str]:
        """One line per missed target."""
        out = []
        for s in self.speeds:
            for m in s.matches:
                if m.checked and not m.passed:
                    out.append(f"omega = {s.speed:g} rad/s, FE mode {m.fe:.6g} ({m.kind}): "
                               f"frequency error {m.frequency_error:.2e}, decay-rate error "
                               f"{m.decay_error:.2e}")
        return out


def validation_speeds(reduced: ReducedModel) -> tuple[float, ...]:
    """0, ``speed_max/2``, ``speed_max``, and midway between the stability threshold and
    ``speed_max`` when the threshold lies below ``speed_max`` [rad/s]; for a model with
    terms in ``1/omega`` (one-signed range) the three speeds that divide its range in
    four, evenly in ``log|omega|``."""
    if reduced.has_inverse_terms:
        low, high = reduced.speed_range
        sizes = np.geomspace(abs(high), abs(low), 5)[1:4]
        return tuple(float(math.copysign(v, low)) for v in sizes)
    top = reduced.speed_max
    speeds = [0.0, top / 2, top]
    threshold = reduced.stability_threshold
    if math.isfinite(threshold) and threshold < top:
        speeds.insert(2, 0.5 * (threshold + top))
    return tuple(speeds)


def fe_eigenvalues(model: Model, speed: float, band: float, matrices=None,
                   options: EigenOptions = EigenOptions(),
                   full_system=None) -> tuple[np.ndarray, tuple]:
    """The full FE model's elastic eigenvalues below ``band/2`` [Hz] at ``speed``, one of
    each conjugate pair, with their kinds (``full_system``: instead of ``matrices``, a
    callable giving them, ``full_system(speed, band)``)."""
    if full_system is not None:
        return full_system(speed, band)
    matrices = assemble(model) if matrices is None else matrices
    system = system_at(matrices, speed, damping_spec(model))
    count = 8
    while True:
        found = modes(system, count, options)
        if np.abs(found.eigenvalues[-1]) > np.pi * band or count >= 2 * matrices.n_dof:
            break
        count *= 2
    keep = [(lam, kind) for lam, kind in zip(found.eigenvalues, found.kinds)
            if kind != "rigid" and abs(lam) < np.pi * band]
    return np.array([k[0] for k in keep]), tuple(k[1] for k in keep)


#: Units of the inputs the validation pulses: forces and moments (a rail position input
#: of a wheelset on its contact stays at rest; the forces on its wheels excite it).
PULSED_UNITS = ("N", "N.m")


def pulse_amplitudes(input_units, options: ValidationOptions) -> np.ndarray:
    """The pulse's amplitude on every input: ``pulse_force * (1 - 0.13 j) * (-1)^j`` on
    the ``j``-th input, 0 on an input that is not a force or a moment."""
    return np.array([options.pulse_force * (1.0 - 0.13 * j) * (-1.0) ** j
                     if unit in PULSED_UNITS else 0.0 for j, unit in enumerate(input_units)])


def pulse_input(reduced: ReducedModel, speed: float, options: ValidationOptions) -> np.ndarray:
    """fmpy input signal: ``omega`` held at ``speed``, a rectangular pulse of distinct
    amplitude and sign on every force input (:func:`pulse_amplitudes`)."""
    t_end = options.pulse_duration
    times = np.array([0.0, t_end, t_end, options.duration])
    on = np.array([1.0, 1.0, 0.0, 0.0])
    signal = np.zeros(len(times), dtype=[("time", float), ("omega", float)]
                      + [(name, float) for name in reduced.input_names])
    signal["time"] = times
    signal["omega"] = speed
    for name, amplitude in zip(reduced.input_names,
                               pulse_amplitudes(reduced.input_units, options)):
        signal[name] = on * amplitude
    return signal


def simulate(fmu_path: str, reduced: ReducedModel, speed: float,
             options: ValidationOptions) -> tuple[np.ndarray, np.ndarray]:
    """``(time, outputs)`` of the FMU under :func:`pulse_input` (fmpy, co-simulation)."""
    from fmpy import simulate_fmu

    result = simulate_fmu(str(fmu_path), stop_time=options.duration,
                          output_interval=options.sample_interval,
                          input=pulse_input(reduced, speed, options),
                          output=list(reduced.output_names))
    outputs = np.column_stack([result[name] for name in reduced.output_names])
    if len(result) < round(options.duration / options.sample_interval):
        raise RuntimeError(f"{fmu_path}: the simulation at omega = {speed:g} rad/s stopped "
                           f"at t = {result['time'][-1]:g} s")
    return result["time"], outputs


def free_response_start(reduced: ReducedModel, speed: float,
                        options: ValidationOptions) -> np.ndarray:
    """The reduced model's state at the first sample given to ERA: the pulse of
    :func:`pulse_input`, then ``settle`` of free response (exact exponentials)."""
    A, B = reduced.A(speed), reduced.B
    n, m = B.shape
    u = pulse_amplitudes(reduced.input_units, options)
    augmented = np.zeros((n + m, n + m))
    augmented[:n, :n], augmented[:n, n:] = A, B
    x = sla.expm(augmented * options.pulse_duration)[:n, n:] @ u
    return sla.expm(A * options.settle) @ x


def predicted_amplitudes(reduced: ReducedModel, speed: float, fe: np.ndarray,
                         output_rms: np.ndarray, options: ValidationOptions) -> np.ndarray:
    """How strongly each FE mode shows in the free response the validation identifies.

    The reduced model's modal decomposition of the free response from
    :func:`free_response_start`: each mode's contribution ``(C v_i)(w_i^T x_0)`` to the
    outputs, scaled by each output's RMS (as ERA scales them), its largest entry over
    the largest of all modes (as :attr:`~.IdentifiedPoles.relative_amplitude`).  The FE
    modes are matched one to one to the reduced eigenvalues.
    """
    lam, V = np.linalg.eig(reduced.A(speed))
    z = np.linalg.solve(V, free_response_start(reduced, speed, options))
    contribution = (reduced.C_at(speed) @ V) * z[None, :]
    rms = np.where(output_rms > 0, output_rms, 1.0)
    scaled = np.max(np.abs(contribution) / rms[:, None], axis=0)
    relative = scaled / scaled.max()
    match = match_eigenvalues(fe, lam)
    return np.where(match >= 0, relative[match], 0.0)


def _clusters(values: np.ndarray, tolerance: float) -> tuple[np.ndarray, np.ndarray]:
    """Distinct values (relative distance above ``tolerance``) and each value's index
    among them."""
    distinct, index = [], np.zeros(len(values), int)
    for i, v in enumerate(values):
        near = [k for k, d in enumerate(distinct)
                if abs(v - d) <= tolerance * max(abs(v), 1.0)]
        if near:
            index[i] = near[0]
        else:
            index[i] = len(distinct)
            distinct.append(v)
    return np.array(distinct, complex), index


def match_poles(fe: np.ndarray, kinds, fit: IdentifiedPoles, excitation: np.ndarray,
                options: ValidationOptions) -> tuple[PoleMatch, ...]:
    """Each FE eigenvalue with its identified pole (one to one), errors and verdict.

    An FE mode is held to the targets when its predicted ``excitation`` reaches
    ``options.observable``; one that no identified pole is left for then fails.  Equal
    FE eigenvalues (a lateral pair at rest: one eigenvalue with a two-dimensional
    eigenspace) are one pole to the identification and share it.
    """
    upper = np.flatnonzero(fit.poles.imag >= 0)
    distinct, cluster = _clusters(fe, options.degenerate)
    match = match_eigenvalues(distinct, fit.poles[upper])[cluster]
    out = []
    for lam, kind, j, excited in zip(fe, kinds, match, excitation):
        checked = bool(excited >= options.observable)
        if j < 0:
            out.append(PoleMatch(fe=complex(lam), identified=complex(math.nan, math.nan),
                                 kind=kind, excitation=float(excited), amplitude=math.nan,
                                 frequency_error=math.inf, decay_error=math.inf,
                                 checked=checked, passed=not checked))
            continue
        pole = fit.poles[upper[j]]
        amplitude = float(fit.relative_amplitude[upper[j]])
        # an overdamped FE mode (real: a creep-damped motion of a rolling wheelset) has
        # no frequency to be relative to: the identified pole's against its size
        df = abs(pole.imag - lam.imag) / (abs(lam.imag) if lam.imag else abs(lam))
        da = abs(pole.real - lam.real) / abs(lam.real)
        ok = df <= options.frequency_target and da <= options.decay_target
        out.append(PoleMatch(fe=complex(lam), identified=complex(pole), kind=kind,
                             excitation=float(excited), amplitude=amplitude,
                             frequency_error=float(df), decay_error=float(da),
                             checked=checked, passed=bool(ok or not checked)))
    return tuple(out)


@limited_blas
def validate(fmu_path: str, model: Model, reduced: ReducedModel,
             options: ValidationOptions = ValidationOptions(),
             speeds: tuple[float, ...] | None = None, matrices=None,
             full_system=None) -> ValidationReport:
    """Simulate, identify and compare at every validation speed (see the module doc).

    ``matrices``: the full model's assembled matrices, default ``model``'s with the
    reduced model's supports (a wheelset standing on its contact passes them with the
    contact, :func:`wheelset.vehicle.embedded_contact.full_matrices`).  ``full_system``:
    instead, a callable giving the full model's eigenvalues and kinds as
    :func:`fe_eigenvalues` does, ``full_system(speed, band)`` (a wheelset rolling on
    its contact, whose creep forces divide by the speed:
    :meth:`wheelset.vehicle.system.monolithic.RollingInsideReference.modes_below`)."""
    band = float(reduced.metadata["fmax_hz"])
    nyquist = 0.5 / options.sample_interval
    if nyquist <= band:
        raise ValueError(f"sample_interval: Nyquist frequency {nyquist:g} Hz is not above "
                         f"the reduction band {band:g} Hz")
    if matrices is None and full_system is None:
        matrices = assemble(model, supports=reduced.metadata.get("supports", "ground"))
    results = []
    for speed in validation_speeds(reduced) if speeds is None else speeds:
        time, outputs = simulate(fmu_path, reduced, speed, options)
        first = int(round((options.pulse_duration + options.settle) / options.sample_interval))
        fit = era(outputs[first:], options.sample_interval, options.era)
        fe, kinds = fe_eigenvalues(model, speed, band, matrices, options.eigen, full_system)
        rms = np.sqrt(np.mean(outputs[first:] ** 2, axis=0))
        excitation = predicted_amplitudes(reduced, speed, fe, rms, options)
        results.append(SpeedValidation(speed=float(speed),
                                       matches=match_poles(fe, kinds, fit, excitation,
                                                           options),
                                       fit=fit, time=time, outputs=outputs,
                                       first_sample=first))
    return ValidationReport(speeds=tuple(results), output_names=reduced.output_names,
                            output_units=reduced.output_units, band=band,
                            threshold=reduced.stability_threshold, options=options)


def table(report: ValidationReport) -> str:
    """The result table (markdown): every FE mode, its identified pole and the errors."""
    o = report.options
    lines = [f"| omega [rad/s] | kind | FE alpha [1/s] | FE f [Hz] | identified alpha [1/s] | "
             f"identified f [Hz] | f error (<= {o.frequency_target:g}) | alpha error "
             f"(<= {o.decay_target:g}) | excitation (predicted) | identified amplitude | "
             "result |",
             "|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---|"]
    for s in report.speeds:
        for m in s.matches:
            verdict = "pass" if m.passed else "FAIL"
            if not m.checked:
                verdict = "not excited"
            lines.append(
                f"| {s.speed:g} | {m.kind} | {m.fe.real:.5f} | {m.fe.imag / (2 * np.pi):.4f} | "
                f"{m.identified.real:.5f} | {m.identified.imag / (2 * np.pi):.4f} | "
                f"{m.frequency_error:.1e} | {m.decay_error:.1e} | {m.excitation:.2g} | "
                f"{m.amplitude:.2g} | {verdict} |")
    return "\n".join(lines)


def markdown(report: ValidationReport, figures: dict[str, str], fmu_name: str) -> str:
    """The validation report: method, table, verdict and figures."""
    o = report.options
    threshold = ("none up to speed.max" if not math.isfinite(report.threshold)
                 else f"{report.threshold:.2f} rad/s (speeds above it are unstable: growth "
                      "rates are identified and checked)")
    verdict = "every target met" if report.passed else "TARGETS MISSED:\n\n" + "\n".join(
        f"- {f}" for f in report.failures)
    body = [
        f"# Time-domain validation of {fmu_name}",
        "",
        f"The FMU was simulated by `fmpy.simulate_fmu` at each speed for {o.duration:g} s with "
        f"a communication step of {o.sample_interval:g} s, excited by a {o.pulse_duration:g} s "
        f"rectangular force pulse (up to {o.pulse_force:g} N, a different amplitude and sign "
        "on every wheel input). Its poles were identified from the outputs alone by the "
        "eigensystem realization algorithm over all outputs together (RMS-scaled, model "
        "order from the Hankel singular values), on the free response from "
        f"{o.settle:g} s after the pulse, and matched to the full finite-element eigenvalues "
        f"at that speed. Checked: every elastic FE mode below fmax/2 = {report.band / 2:g} Hz "
        f"that the pulse excites (its predicted share of the free response, from the "
        f"reduced model's modes, at least {o.observable:g} of the strongest mode's), "
        "matched one to one to the identified poles; an excited mode that is not "
        "identified fails.",
        "",
        f"Stability threshold of the model: {threshold}.",
        "",
        f"Result: {verdict}",
        "",
        table(report),
        "",
        "| omega [rad/s] | identified order | Hankel singular value at the cut |",
        "|---:|---:|---:|",
    ]
    for s in report.speeds:
        cut = s.fit.singular_values[s.fit.order - 1]
        body.append(f"| {s.speed:g} | {s.fit.order} | {cut:.1e} |")
    body.append("")
    for title, path in figures.items():
        body += [f"## {title}", "", f"![{title}]({path})", ""]
    return "\n".join(body)
