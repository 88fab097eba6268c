"""The reduced wheelset model: a speed-affine state-space system with named ports, and
its ``.npz`` file format.

Fixed (inertial) frame, spin speed ``W`` [rad/s] as the scheduling parameter::

    x' = A(W) x + B u,    y = C(W) x + D u,    A(W) = A0 + W*A1 [+ A_inverse/W]

A wheelset rolling on its contacts inside the model (the creep forces divide by the
travel speed ``V = -W r0``: :mod:`wheelset.vehicle.embedded_contact`) has the optional
terms ``A_inverse/W`` and ``C(W) = C + C_inverse/W`` and a one-signed speed range
``speed_range`` (``metadata["speed_range"]``); every other model is speed-affine over
``[-speed_max, speed_max]``.

The state is ``x = [eta, eta']``, the generalised coordinates of a Ritz basis ``T``
(``q = T eta``, see :mod:`wheelset.reduction`) and their rates.  The projected second-
order matrices are kept (``mass``, ``stiffness``, ``gyroscopic``, ``bearing_damping`` and
the shaft's ``shaft_mass``, ``shaft_stiffness`` with their products with the rotation
generator), so :meth:`ReducedModel.with_damping` re-derives ``A0``, ``A1`` for other
damping coefficients without the finite-element model.

This module is shipped alone inside the FMU and imported there by path: it imports only
numpy, scipy and the standard library.  It deliberately has no ``from __future__ import
annotations``: string annotations make :func:`dataclasses.dataclass` look the module up
in ``sys.modules``, which fails for a module executed by path before it is registered.
"""

import json
import math
import zipfile
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import scipy.linalg as sla

#: Identifies the file format; a file with another value is refused.
FORMAT_VERSION = "wheelset-reduced-model/1"
DAMPING_FRAMES = ("rotating", "stationary")

_MATRIX_FIELDS = ("A0", "A1", "B", "C", "D", "mass", "stiffness", "gyroscopic",
                  "bearing_damping", "shaft_mass", "shaft_stiffness", "shaft_mass_rotation",
                  "shaft_stiffness_rotation")
_SECOND_ORDER = _MATRIX_FIELDS[5:]
_NAME_FIELDS = ("input_names", "input_units", "output_names", "output_units")
_SCALAR_FIELDS = ("speed_max", "stability_threshold", "damping_mass_coefficient",
                  "damping_stiffness_coefficient")
#: Optional matrices: terms in 1/W, a file holds them only when the model has them.
_INVERSE_FIELDS = ("A_inverse", "C_inverse")


class StateSpaceFileError(ValueError):
    """A reduced-model file is missing, damaged, foreign or of another format version."""


def speed_affine(mass: np.ndarray, stiffness: np.ndarray, gyroscopic: np.ndarray,
                 damping: np.ndarray, circulatory: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(A0, A1)`` of ``M eta'' + (W*G + C) eta' + (K - W*H) eta = f``.

    Parameters
    ----------
    mass, stiffness, gyroscopic : ndarray, shape (k, k)
        M, K, G (G per unit speed).
    damping : ndarray, shape (k, k)
        C, all viscous damping (shaft damping of either frame plus the bearings).
    circulatory : ndarray, shape (k, k)
        H, the rotating damping times the rotation generator, per unit speed.
    """
    k = mass.shape[0]
    factor = sla.cho_factor(mass)
    zero, eye = np.zeros((k, k)), np.eye(k)
    A0 = np.block([[zero, eye], [-sla.cho_solve(factor, stiffness),
                                 -sla.cho_solve(factor, damping)]])
    A1 = np.block([[zero, zero], [sla.cho_solve(factor, circulatory),
                                  -sla.cho_solve(factor, gyroscopic)]])
    return A0, A1


def _array_field(**kwargs):
    return field(repr=False, **kwargs)


@dataclass(frozen=True, eq=False)
class ReducedModel:
    """A reduced wheelset model with named ports (frozen, arrays read-only; compared by
    identity, as numpy arrays have no single truth value).

    Attributes
    ----------
    A0, A1 : ndarray, shape (n, n)
        ``A(W) = A0 + W*A1`` [1/s, -].
    B : ndarray, shape (n, m)
        Inputs: the contact forces ``F_{wheel}_{x,y,z}`` [N].
    C, D : ndarray, shape (p, n), (p, m)
        Outputs: ``d_{wheel}_{x,y,z}`` [m], ``phi_{wheel}`` [rad],
        ``F_{bearing}_{x,y,z}`` [N].
    input_names, input_units, output_names, output_units : tuple of str
    speed_max : float
        Top of the speed range the model was checked over [rad/s].
    stability_threshold : float
        Lowest speed with an unstable mode [rad/s]; nan when stable up to ``speed_max``.
    mass, stiffness, gyroscopic, bearing_damping : ndarray, shape (k, k)
        Projected second-order matrices, ``k = n/2``.
    shaft_mass, shaft_stiffness : ndarray, shape (k, k)
        Projected ``M_s``, ``K_s`` of the shaft, for ``B = a*M_s + b*K_s``.
    shaft_mass_rotation, shaft_stiffness_rotation : ndarray, shape (k, k)
        Projected ``M_s R`` and ``K_s R`` (``R`` the rotation generator), for the
        circulatory term of rotating damping.
    damping_mass_coefficient, damping_stiffness_coefficient : float
        a [1/s], b [s] in ``A0``, ``A1``.
    damping_frame : str
        ``"rotating"`` (material damping) or ``"stationary"``.
    report_speeds : ndarray, shape (s,)
        Speeds of the truncation-error report [rad/s].
    full_eigenvalues : ndarray of complex, shape (s, e)
        The full model's eigenvalues there [1/s, rad/s], nan-padded.
    metadata : dict
        JSON-serialisable: model name, model SHA-256, package version, options, time.
    """

    A0: np.ndarray = _array_field()
    A1: np.ndarray = _array_field()
    B: np.ndarray = _array_field()
    C: np.ndarray = _array_field()
    D: np.ndarray = _array_field()
    input_names: tuple[str, ...]
    input_units: tuple[str, ...]
    output_names: tuple[str, ...]
    output_units: tuple[str, ...]
    speed_max: float
    stability_threshold: float
    mass: np.ndarray = _array_field()
    stiffness: np.ndarray = _array_field()
    gyroscopic: np.ndarray = _array_field()
    bearing_damping: np.ndarray = _array_field()
    shaft_mass: np.ndarray = _array_field()
    shaft_stiffness: np.ndarray = _array_field()
    shaft_mass_rotation: np.ndarray = _array_field()
    shaft_stiffness_rotation: np.ndarray = _array_field()
    damping_mass_coefficient: float
    damping_stiffness_coefficient: float
    damping_frame: str
    report_speeds: np.ndarray = _array_field(default_factory=lambda: np.zeros(0))
    full_eigenvalues: np.ndarray = _array_field(default_factory=lambda: np.zeros((0, 0),
                                                                                 complex))
    metadata: dict = field(default_factory=dict)
    #: ``A(W)``'s term in ``1/W`` (None: none), shape (n, n) [rad/s^2]
    A_inverse: np.ndarray | None = _array_field(default=None)
    #: ``C(W)``'s term in ``1/W`` (None: none), shape (p, n)
    C_inverse: np.ndarray | None = _array_field(default=None)

    def __post_init__(self):
        for name in _MATRIX_FIELDS + ("report_speeds",) + tuple(
                n for n in _INVERSE_FIELDS if getattr(self, n) is not None):
            array = np.array(getattr(self, name), dtype=float)
            array.flags.writeable = False
            object.__setattr__(self, name, array)
        eig = np.array(self.full_eigenvalues, dtype=complex)
        eig.flags.writeable = False
        object.__setattr__(self, "full_eigenvalues", eig)
        for name in _NAME_FIELDS:
            object.__setattr__(self, name, tuple(str(s) for s in getattr(self, name)))
        for name in _SCALAR_FIELDS:
            object.__setattr__(self, name, float(getattr(self, name)))
        problems = _problems(self)
        if problems:
            raise ValueError("inconsistent reduced model:\n" + "\n".join(
                f"  - {p}" for p in problems))

    # ------------------------------------------------------------------ structure
    @property
    def n_states(self) -> int:
        return self.A0.shape[0]

    @property
    def n_inputs(self) -> int:
        return self.B.shape[1]

    @property
    def n_outputs(self) -> int:
        return self.C.shape[0]

    def input_index(self, name: str) -> int:
        """Column of ``B`` of the input port ``name``."""
        return _index(self.input_names, name, "input")

    def output_index(self, name: str) -> int:
        """Row of ``C`` of the output port ``name``."""
        return _index(self.output_names, name, "output")

    # ------------------------------------------------------------------ behaviour
    @property
    def speed_range(self) -> tuple[float, float]:
        """``(lowest, highest)`` spin speed the model holds for [rad/s]:
        ``metadata["speed_range"]`` when given (a model with terms in ``1/W``), else
        ``(-speed_max, speed_max)``."""
        given = self.metadata.get("speed_range")
        if given is None:
            return (-self.speed_max, self.speed_max)
        return (float(given[0]), float(given[1]))

    @property
    def has_inverse_terms(self) -> bool:
        """True for a model with terms in ``1/W`` (:attr:`A_inverse`, :attr:`C_inverse`)."""
        return self.A_inverse is not None or self.C_inverse is not None

    def _inverse_speed(self, speed: float) -> float:
        if not speed != 0.0:
            raise ValueError(f"speed: the model has terms in 1/omega (creep forces): "
                             f"expected a non-zero speed, found {speed!r} rad/s")
        return 1.0 / speed

    def A(self, speed: float) -> np.ndarray:
        """State matrix at spin speed ``speed`` [rad/s]."""
        if self.A_inverse is None:
            return self.A0 + speed * self.A1
        return self.A0 + speed * self.A1 + self._inverse_speed(speed) * self.A_inverse

    def C_at(self, speed: float) -> np.ndarray:
        """Output matrix at spin speed ``speed`` [rad/s] (``C`` but for a model with
        :attr:`C_inverse`)."""
        if self.C_inverse is None:
            return self.C
        return self.C + self._inverse_speed(speed) * self.C_inverse

    def eigenvalues(self, speed: float) -> np.ndarray:
        """Every eigenvalue of ``A(speed)``, sorted by ``|lambda|`` [1/s, rad/s]."""
        lam = np.linalg.eigvals(self.A(speed))
        return lam[np.argsort(np.abs(lam), kind="stable")]

    def input_ramps(self):
        """``N`` (``m x m``) of the inputs that ramp over a co-simulation step (a rail
        position with its rate: ``metadata["input_ramps"]``, pairs of input indices;
        :func:`wheelset.reduction.stepping.zoh`), or None when every input is held."""
        pairs = self.metadata.get("input_ramps") or ()
        if not pairs:
            return None
        N = np.zeros((self.n_inputs, self.n_inputs))
        for position, rate in pairs:
            N[int(position), int(rate)] = 1.0
        return N

    @property
    def rigid_coordinates(self) -> int:
        """Rigid-body modes carried as the first coordinates (free supports), else 0."""
        return int(self.metadata.get("n_rigid_carried", 0))

    def elastic_eigenvalues(self, speed: float, content: float = 0.99) -> np.ndarray:
        """The eigenvalues of ``A(speed)`` less the exact zeros of the carried rigid-body
        coordinates, sorted by ``|lambda|``: the ones that decide stability.

        ``r`` rigid coordinates (zero stiffness) give ``r + nullity(C_rr)`` zero
        eigenvalues, ``C_rr`` the damping and gyroscopic block acting on them: a Jordan
        pair each where nothing acts on them (split by round-off, one half seemingly
        growing), one where the gyroscopic coupling of the tilts makes nutation of the
        rest.  They are the ones of smallest ``|lambda|`` among the eigenvectors lying in
        the rigid coordinates (share of at least ``content``).
        """
        lam, V = np.linalg.eig(self.A(speed))
        r = self.rigid_coordinates
        if r:
            mass, stiffness, gyroscopic, damping, _ = self.second_order()
            # the rigid coordinates the stiffness leaves free (all of them, but for a
            # wheelset standing on its contact: wheelset.vehicle.embedded_contact)
            _, s_k, vt = np.linalg.svd(stiffness[:r, :r])
            free = vt[s_k <= 1e-12 * np.abs(stiffness).max()].T
            r_free = free.shape[1]
            rates = speed * gyroscopic + damping
            if self.A_inverse is not None:  # the creep damping, in A's rate block
                k = mass.shape[0]
                rates = rates - mass @ self.A_inverse[k:, k:] * self._inverse_speed(speed)
            block = free.T @ rates[:r, :r] @ free
            scale = np.abs(rates).max()
            sigma = np.linalg.svd(block, compute_uv=False)
            zeros = (r_free + int(np.sum(sigma <= 1e-12 * scale)) if scale > 0
                     else 2 * r_free)
            k = mass.shape[0]
            share = (np.abs(V[:r]) ** 2).sum(axis=0) / (np.abs(V[:k]) ** 2).sum(axis=0)
            candidates = np.flatnonzero(share >= content)
            drop = candidates[np.argsort(np.abs(lam[candidates]))][:zeros]
            lam = np.delete(lam, drop)
        return lam[np.argsort(np.abs(lam), kind="stable")]

    def frequency_response(self, speed: float, frequencies_hz) -> np.ndarray:
        """``H(i*omega) = C (i*omega*I - A)^-1 B + D``, shape ``(n_freq, p, m)``.

        Parameters
        ----------
        speed : float
            [rad/s]
        frequencies_hz : array_like
            [Hz]
        """
        A, C = self.A(speed), self.C_at(speed)
        eye = np.eye(self.n_states)
        out = np.empty((len(frequencies_hz), self.n_outputs, self.n_inputs), complex)
        for i, f in enumerate(np.asarray(frequencies_hz, dtype=float)):
            out[i] = C @ np.linalg.solve(2j * np.pi * f * eye - A, self.B) + self.D
        return out

    def static_gain(self, speed: float = 0.0) -> np.ndarray:
        """``-C A(speed)^-1 B + D``, shape ``(p, m)``."""
        return self.D - self.C_at(speed) @ np.linalg.solve(self.A(speed), self.B)

    def discretize(self, speed: float, step: float) -> tuple[np.ndarray, np.ndarray]:
        """Exact zero-order-hold step ``x[k+1] = Ad x[k] + Bd u[k]`` over ``step`` [s],
        from one matrix exponential of ``[[A, B], [0, 0]]*step``."""
        n, m = self.n_states, self.n_inputs
        big = np.zeros((n + m, n + m))
        big[:n, :n] = self.A(speed) * step
        big[:n, n:] = self.B * step
        ramps = self.input_ramps()
        if ramps is not None:  # inputs that move with their rates over the step
            big[n:, n:] = ramps * step
        e = sla.expm(big)
        return e[:n, :n], e[:n, n:]

    def with_damping(self, mass_coefficient: float,
                     stiffness_coefficient: float) -> "ReducedModel":
        """The same model with shaft damping ``B = a*M_s + b*K_s``.

        Parameters
        ----------
        mass_coefficient : float
            a [1/s], >= 0.
        stiffness_coefficient : float
            b [s], >= 0.

        The stability threshold is not recomputed: it is set to nan (unknown).
        """
        a, b = float(mass_coefficient), float(stiffness_coefficient)
        for name, value in (("mass_coefficient", a), ("stiffness_coefficient", b)):
            if not math.isfinite(value) or value < 0.0:
                raise ValueError(f"{name}: expected a finite non-negative number, "
                                 f"found {value!r}")
        A0, A1 = speed_affine(*self.second_order(a, b))
        return replace(self, A0=A0, A1=A1, damping_mass_coefficient=a,
                       damping_stiffness_coefficient=b, stability_threshold=math.nan)

    def second_order(self, mass_coefficient: float | None = None,
                     stiffness_coefficient: float | None = None):
        """``(M, K, G, C, H)`` for :func:`speed_affine` with damping coefficients a, b
        (default: the model's)."""
        a = self.damping_mass_coefficient if mass_coefficient is None else mass_coefficient
        b = (self.damping_stiffness_coefficient if stiffness_coefficient is None
             else stiffness_coefficient)
        shaft = a * self.shaft_mass + b * self.shaft_stiffness
        rotating = self.damping_frame == "rotating"
        circulatory = (a * self.shaft_mass_rotation + b * self.shaft_stiffness_rotation
                       if rotating else np.zeros_like(shaft))
        return (self.mass, self.stiffness, self.gyroscopic, self.bearing_damping + shaft,
                circulatory)


# --------------------------------------------------------------------------- explicit steps

#: Damping ratio below which an eigenvalue is marginal for :func:`euler_step_limit`
#: (the decay floor of the truncation-error report: near a stability boundary).
MARGINAL_DAMPING = 1e-3


@dataclass(frozen=True)
class EulerLimit:
    """The largest step of forward Euler that no damped mode grows under.

    Attributes
    ----------
    step : float
        ``h_max`` [s]; inf when no eigenvalue limits it.
    eigenvalue : complex
        The eigenvalue that sets it [1/s, rad/s]; nan when none does.
    speed : float
        The spin speed where it is set [rad/s]; nan for a set of eigenvalues alone.
    marginal : int
        Eigenvalues left out as marginal (damping ratio below the floor), summed over
        the speeds.
    """

    step: float
    eigenvalue: complex
    speed: float
    marginal: int


def euler_step_limit(eigenvalues, marginal_damping: float = MARGINAL_DAMPING) -> EulerLimit:
    """The largest step ``h`` [s] of forward Euler, ``x[k+1] = (I + h A) x[k]``, for which
    ``|1 + h lambda| <= 1`` for every damped eigenvalue ``lambda`` of ``A``.

    ``|1 + h lambda|^2 = 1 + 2 h Re(lambda) + h^2 |lambda|^2``, so a mode with
    ``Re(lambda) < 0`` allows ``h <= -2 Re(lambda) / |lambda|^2 = 2 zeta / |lambda|``
    (``zeta = -Re(lambda)/|lambda|`` its damping ratio): an overdamped real eigenvalue
    ``-a`` allows ``2/a``, a lightly damped fast mode much less than ``2/|lambda|``.

    Marginal eigenvalues, those with ``zeta < marginal_damping``, are left out and
    counted: a zero eigenvalue (a rigid-body coordinate) is neutral for every ``h``,
    while an undamped or growing one (``zeta <= 0``) grows under forward Euler for every
    ``h > 0``, and a barely damped one (a mode at a stability threshold) needs a step
    that vanishes with its damping.  No step size makes these stable; forward Euler adds
    about ``h |lambda|^2 / 2`` [1/s] to their growth rate.

    Parameters
    ----------
    eigenvalues : array_like of complex
        [1/s, rad/s]
    marginal_damping : float
        Damping ratio below which an eigenvalue is marginal [-].

    Examples
    --------
    A damped oscillator ``x'' + 2 zeta w x' + w^2 x = 0`` allows ``h = 2 zeta / w``:

    >>> zeta, w = 0.05, 100.0
    >>> lam = np.roots([1.0, 2 * zeta * w, w ** 2])
    >>> round(euler_step_limit(lam).step / (2 * zeta / w), 12)
    1.0
    """
    lam = np.asarray(eigenvalues, dtype=complex).ravel()
    size = np.abs(lam)
    damping = -lam.real / np.where(size > 0, size, 1.0)  # 0 for a zero eigenvalue
    damped = damping >= marginal_damping
    marginal = int(np.count_nonzero(~damped))
    if not damped.any():
        return EulerLimit(step=math.inf, eigenvalue=complex(math.nan, math.nan),
                          speed=math.nan, marginal=marginal)
    limits = -2.0 * lam.real[damped] / size[damped] ** 2
    i = int(np.argmin(limits))
    return EulerLimit(step=float(limits[i]), eigenvalue=complex(lam[damped][i]),
                      speed=math.nan, marginal=marginal)


def euler_step_limit_over_speeds(model: ReducedModel, speeds=None,
                                 marginal_damping: float = MARGINAL_DAMPING) -> EulerLimit:
    """:func:`euler_step_limit` of ``A(omega)`` at each of ``speeds`` [rad/s] (default
    201 over ``[-speed_max, speed_max]``), the smallest; the carried rigid-body zeros
    (free supports) are left out beforehand
    (:meth:`~.ReducedModel.elastic_eigenvalues`)."""
    if speeds is None:
        speeds = np.linspace(-model.speed_max, model.speed_max, 201)
    worst, marginal = None, 0
    for speed in np.asarray(speeds, dtype=float).ravel():
        limit = euler_step_limit(model.elastic_eigenvalues(float(speed)), marginal_damping)
        marginal += limit.marginal
        if worst is None or limit.step < worst.step:
            worst = replace(limit, speed=float(speed))
    if worst is None:
        raise ValueError("speeds: expected at least one speed [rad/s], found none")
    return replace(worst, marginal=marginal)


def _index(names: tuple[str, ...], name: str, kind: str) -> int:
    try:
        return names.index(name)
    except ValueError:
        raise KeyError(f"no {kind} port {name!r}; the model has {', '.join(names)}") from None


def _problems(model: ReducedModel) -> list[str]:
    """Every inconsistency of shapes, values and names, each naming the field."""
    out = []
    shapes = {name: getattr(model, name).shape for name in _MATRIX_FIELDS}
    if len(shapes["A0"]) != 2 or shapes["A0"][0] != shapes["A0"][-1]:
        return [f"A0: expected a square matrix, found shape {shapes['A0']}"]
    n = shapes["A0"][0]
    m, p = len(model.input_names), len(model.output_names)
    expected = {"A0": (n, n), "A1": (n, n), "B": (n, m), "C": (p, n), "D": (p, m)}
    expected.update({name: (n // 2, n // 2) for name in _SECOND_ORDER})
    if n % 2:
        out.append(f"A0: expected an even number of states [eta, eta'], found {n}")
    for name, shape in expected.items():
        if shapes[name] != shape:
            out.append(f"{name}: expected shape {shape}, found {shapes[name]}")
        elif not np.all(np.isfinite(getattr(model, name))):
            out.append(f"{name}: contains non-finite values")
    for names, units in (("input_names", "input_units"), ("output_names", "output_units")):
        if len(getattr(model, names)) != len(getattr(model, units)):
            out.append(f"{units}: expected {len(getattr(model, names))} units, one per "
                       f"port, found {len(getattr(model, units))}")
        if len(set(getattr(model, names))) != len(getattr(model, names)):
            out.append(f"{names}: duplicate port names")
    if model.damping_frame not in DAMPING_FRAMES:
        out.append(f"damping_frame: expected one of {DAMPING_FRAMES}, found "
                   f"{model.damping_frame!r}")
    if not (math.isfinite(model.speed_max) and model.speed_max > 0):
        out.append(f"speed_max: expected a positive number, found {model.speed_max!r}")
    for name in ("damping_mass_coefficient", "damping_stiffness_coefficient"):
        value = getattr(model, name)
        if not (math.isfinite(value) and value >= 0):
            out.append(f"{name}: expected a finite non-negative number, found {value!r}")
    if model.report_speeds.ndim != 1:
        out.append(f"report_speeds: expected a vector, found shape {model.report_speeds.shape}")
    elif model.full_eigenvalues.ndim != 2 or \
            model.full_eigenvalues.shape[0] != len(model.report_speeds):
        out.append(f"full_eigenvalues: expected shape ({len(model.report_speeds)}, e), one "
                   f"row per report speed, found {model.full_eigenvalues.shape}")
    for name, shape in (("A_inverse", (n, n)), ("C_inverse", (p, n))):
        value = getattr(model, name)
        if value is None:
            continue
        if value.shape != shape:
            out.append(f"{name}: expected shape {shape}, found {value.shape}")
        elif not np.all(np.isfinite(value)):
            out.append(f"{name}: contains non-finite values")
    given = model.metadata.get("speed_range")
    if given is not None:
        try:
            low, high = (float(v) for v in given)
        except (TypeError, ValueError):
            low = high = math.nan
        if not (math.isfinite(low) and math.isfinite(high) and low < high
                and abs(low) <= model.speed_max and abs(high) <= model.speed_max):
            out.append(f"metadata speed_range: expected [low, high] inside "
                       f"[-speed_max, speed_max] = [{-model.speed_max}, {model.speed_max}], "
                       f"found {given!r}")
        elif model.has_inverse_terms and not low * high > 0:
            out.append(f"metadata speed_range: terms in 1/omega need a range of one sign, "
                       f"not containing 0; found {given!r}")
    elif model.has_inverse_terms:
        out.append("metadata speed_range: a model with terms in 1/omega needs its speed "
                   "range (of one sign), found none")
    return out


# --------------------------------------------------------------------------- file format

def save(model: ReducedModel, path: str | Path) -> Path:
    """Write ``model`` to the ``.npz`` file ``path``.

    Returns the path written.  The write is not atomic: a command writes through
    :func:`wheelset.fileio.atomic_path` (this module, shipped alone in the FMU, imports
    nothing of the package).
    """
    path = Path(path)
    arrays = {name: getattr(model, name) for name in _MATRIX_FIELDS}
    arrays.update({name: getattr(model, name) for name in _INVERSE_FIELDS
                   if getattr(model, name) is not None})
    arrays.update({name: np.array(getattr(model, name), dtype=str) for name in _NAME_FIELDS})
    arrays.update({name: np.array(getattr(model, name)) for name in _SCALAR_FIELDS})
    arrays.update(format=np.array(FORMAT_VERSION), damping_frame=np.array(model.damping_frame),
                  report_speeds=model.report_speeds, full_eigenvalues=model.full_eigenvalues,
                  metadata=np.array(json.dumps(model.metadata, sort_keys=True)))
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as handle:
        np.savez(handle, **arrays)
    return path


_ALL_KEYS = set(_MATRIX_FIELDS + _NAME_FIELDS + _SCALAR_FIELDS) | {
    "format", "damping_frame", "report_speeds", "full_eigenvalues", "metadata"}


def load(path: str | Path) -> ReducedModel:
    """Read a reduced model written by :func:`save`.

    Raises
    ------
    StateSpaceFileError
        Naming the file and everything wrong with it: unreadable, not an ``.npz``,
        another format or version, missing entries, wrong types or shapes.
    """
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            raw = {key: data[key] for key in data.files}
    except FileNotFoundError as exc:
        raise StateSpaceFileError(f"{path}: no such reduced-model file") from exc
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise StateSpaceFileError(f"{path}: not a reduced-model file (.npz readable "
                                  f"without pickle): {exc}") from exc
    if not isinstance(raw, dict) or "format" not in raw:
        raise StateSpaceFileError(f"{path}: not a reduced-model file: no 'format' entry "
                                  f"(expected {FORMAT_VERSION!r})")
    version = raw["format"]
    if version.shape != () or version.dtype.kind != "U" or str(version) != FORMAT_VERSION:
        raise StateSpaceFileError(f"{path}: format {version!s} is not supported; expected "
                                  f"{FORMAT_VERSION!r}")
    problems = [f"{key}: missing" for key in sorted(_ALL_KEYS - raw.keys())]
    known = _ALL_KEYS | set(_INVERSE_FIELDS)
    problems += [f"{key}: unknown entry" for key in sorted(raw.keys() - known)]
    kwargs = {}
    for key in sorted(known & raw.keys() - {"format"}):
        value, kind = raw[key], raw[key].dtype.kind
        if key in _NAME_FIELDS:
            if value.ndim != 1 or (value.size and kind != "U"):
                problems.append(f"{key}: expected a vector of strings, found {value.dtype} "
                                f"of shape {value.shape}")
            kwargs[key] = tuple(value.tolist()) if value.ndim == 1 else ()
        elif key in ("damping_frame", "metadata"):
            if value.shape != () or kind != "U":
                problems.append(f"{key}: expected a string, found {value.dtype} "
                                f"of shape {value.shape}")
                continue
            kwargs[key] = str(value)
        elif key in _SCALAR_FIELDS:
            if value.shape != () or kind not in "fi":
                problems.append(f"{key}: expected a real number, found {value.dtype} "
                                f"of shape {value.shape}")
                continue
            kwargs[key] = float(value)
        elif kind not in ("fi" + ("c" if key == "full_eigenvalues" else "")):
            problems.append(f"{key}: expected real numbers, found {value.dtype}")
        else:
            kwargs[key] = value
    if "metadata" in kwargs:
        try:
            kwargs["metadata"] = json.loads(kwargs["metadata"])
        except json.JSONDecodeError as exc:
            problems.append(f"metadata: not valid JSON ({exc})")
    if not problems:
        try:
            return ReducedModel(**kwargs)
        except ValueError as exc:
            problems = str(exc).splitlines()[1:]
    listing = "\n".join(f"  - {p.strip(' -')}" for p in problems)
    raise StateSpaceFileError(f"{path}: damaged reduced-model file, {len(problems)} "
                              f"problem(s):\n{listing}")


__all__ = ["FORMAT_VERSION", "MARGINAL_DAMPING", "EulerLimit", "ReducedModel",
           "StateSpaceFileError", "euler_step_limit", "euler_step_limit_over_speeds", "load",
           "save", "speed_affine"]
