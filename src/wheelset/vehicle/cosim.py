"""The discrete-time system that a fixed-step co-simulation master makes of the closed
loop, computed without the FMUs.

A fixed-step (Jacobi) master, libcosim's and fmpy's SSP simulation alike, steps every
FMU over ``[t_k, t_k + h]`` with the inputs it holds, then reads every output and copies
each connected output to its input.  Every connection therefore delays its signal by
one communication step.  With the FMUs' own steps exact:

- wheelset (exact zero-order-hold step of its reduced model)::

      x_{k+1} = Ad x_k + Bd w_k,        y_{k+1} = C x_{k+1} + D (I + h N) w_k

  (``D`` is zero but for the contact forces of a wheelset with its contact inside,
  ``cut = "suspension"``, whose rail positions ramp over the step with their rates,
  ``N``, :mod:`wheelset.vehicle.embedded_contact`; no output fed back depends on an
  input directly.)

- contact and suspension (direct functions of their inputs and of the rail or the bogie
  frame at their current time): the force read after step ``k`` is the law applied to the
  inputs they held during step ``k``, the wheelset's outputs at ``t_k``, and the rail at
  ``t_{k+1}``.  The wheelset holds it during step ``k + 1``::

      w_{k+1} = K_y y_k + K_r u(t_{k+1})

so ``x_{k+1} = Ad x_k + Bd K_y C x_{k-1} + Bd K_r u(t_k)``: the loop's feedback reaches the
wheelset two steps after the motion it responds to.  Its homogeneous part is the
companion matrix :func:`step_matrix`; the loop is stable at step ``h`` when its spectral
radius is below one (:func:`largest_stable_step`).

Initial values: libcosim passes the outputs on once more after initialization, so the
first step already holds the rail's force at ``t = 0`` (``initial = "rail"``); fmpy's SSP
simulation starts every connection at zero (``initial = "zero"``).  Both are as observed
in runs and held to by tests/test_closed_loop.py (plumbing: the other choice differs
from a run well above round-off).

A master that passes values in the order of the FMUs' declared dependencies
(OMSimulator's fixed-step master, ``order = "sorted"``) copies the wheelset's new outputs
to the contacts and suspensions first, then reads their forces, which follow their
inputs at once (their outputs depend on their inputs; the wheelset's on its states only,
so the order has no loop): the forces the wheelset holds during step ``k + 1`` are the
laws at ``t_{k+1}`` itself, one step less late::

      w_{k+1} = K_y y_{k+1} + K_r u(t_{k+1})

and it starts from the rail's force at ``t = 0`` as libcosim does.  It reads an output
that depends on an input after setting that input: the contact forces of a wheelset
with its contact inside are of the new rail, ``y_{k+1} = C x_{k+1} + D w_{k+1}``.

Cut at the suspension, the rails give their chord over the step
(:meth:`~wheelset.vehicle.track.Rail.chord`) and each suspension extrapolates its law
from the communication point before (:func:`~wheelset.vehicle.track.extrapolated`): with
``L_k`` the law at ``t_{k+1}`` of the inputs held over step ``k``, the force read is
``L_k + e (L_k - L_{k-1})`` (in the dependencies' order, the law of the new inputs
against ``L_{k-1}``), which makes the step matrix's state three steps deep
(:func:`step_matrix`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import track
from .coupled import LinearSystem, Loop, close_loop, excitation_channels
from ..reduction.stepping import zoh

INITIAL_CHOICES = ("rail", "zero")
#: How a master passes values at a communication point: every connection one step late
#: (``"jacobi"``: libcosim, fmpy) or in the dependencies' order (``"sorted"``: OMSimulator).
ORDER_CHOICES = ("jacobi", "sorted")


@dataclass(frozen=True, eq=False)
class Feedback:
    """The connection graph as matrices: ``w = K_y y + K_r u`` (forces on the wheelset
    from its outputs ``y`` and the rail channels ``u``).

    Attributes
    ----------
    Ky : ndarray, shape (m, p)
    Kr : ndarray, shape (m, r)
    force_names : tuple of str
        ``element.variable`` of each force.
    """

    Ky: np.ndarray
    Kr: np.ndarray
    force_names: tuple
    rows: tuple  #: row of ``Ky``, ``Kr`` (wheelset input) of each force name
    #: Communication steps each wheelset input's force is extrapolated over (the
    #: suspensions' ``extrapolation``; 0 for the rest), shape (m,).
    extrapolation: np.ndarray


def feedback(wheelset: LinearSystem, loop: Loop) -> Feedback:
    """The feedback of ``loop`` around ``wheelset``, written out from the force laws of
    :mod:`wheelset.vehicle.track` (a second path beside :func:`wheelset.vehicle.coupled.close_loop`).

    Cut at the suspension (``loop.cut``), ``wheelset`` has its contact inside
    (:mod:`wheelset.vehicle.embedded_contact`): the rail channels go to its rail inputs
    as they are (rows of ``K_r`` with a one, no ``K_y``), and only the suspension
    forces are fed back.
    """
    from .embedded_contact import rail_inputs

    m, p = len(wheelset.input_names), len(wheelset.output_names)
    Ky = np.zeros((m, p))
    Kr = np.zeros((m, len(excitation_channels(loop))))
    first_frame = 4 * len(loop.contacts)
    names, rows = [], []
    extrapolation = np.zeros(m)
    for j, (wheel, params) in enumerate(loop.contacts.items()):
        if loop.cut == "suspension":
            for i, name in enumerate(rail_inputs(wheel)):
                Kr[wheelset.input_index(name), 4 * j + i] = 1.0
            continue
        _, law = track.contact_rail(params)
        for i, axis in enumerate("yz"):
            row = wheelset.input_index(f"F_{wheel}_{axis}")
            Ky[row, wheelset.output_index(f"d_{wheel}_{axis}")] = -law.stiffness[i + 1]
            Ky[row, wheelset.output_index(f"v_{wheel}_{axis}")] = -law.damping[i + 1]
            Kr[row, 4 * j + i] = law.stiffness[i + 1]
            Kr[row, 4 * j + 2 + i] = law.damping[i + 1]
            names.append(f"{wheel}.F_{axis}")
            rows.append(row)
    for j, (bearing, params) in enumerate(loop.suspensions.items()):
        law = track.suspension_law(params)
        for i, axis in enumerate("xyz"):
            row = wheelset.input_index(f"F_{bearing}_{axis}")
            Ky[row, wheelset.output_index(f"d_{bearing}_{axis}")] = -law.stiffness[i]
            Ky[row, wheelset.output_index(f"v_{bearing}_{axis}")] = -law.damping[i]
            Kr[row, first_frame + 6 * j + i] = law.stiffness[i]
            Kr[row, first_frame + 6 * j + 3 + i] = law.damping[i]
            extrapolation[row] = params.extrapolation
            names.append(f"{bearing}.F_{axis}")
            rows.append(row)
    if np.any(Ky @ wheelset.D):
        raise ValueError("feedback: a fed-back output of the wheelset depends on its inputs "
                         "directly (an algebraic loop)")
    return Feedback(Ky, Kr, tuple(names), tuple(rows), extrapolation)


def step_matrix(wheelset: LinearSystem, fb: Feedback, h: float) -> np.ndarray:
    """Companion matrix of ``[x_{k+1}, x_k] = S [x_k, x_{k-1}]`` at step ``h`` [s]; with
    forces extrapolated (:attr:`Feedback.extrapolation` ``E``), of ``[x_{k+1}, x_k,
    x_{k-1}]``: the force held over step ``k`` is ``(I + E) K_y C x_{k-1} - E K_y C
    x_{k-2}``."""
    Ad, Bd = zoh(wheelset.A, wheelset.B, h, wheelset.ramps)
    n = Ad.shape[0]
    feed = Bd @ fb.Ky @ wheelset.C
    I, O = np.eye(n), np.zeros((n, n))
    if not np.any(fb.extrapolation):
        return np.block([[Ad, feed], [I, O]])
    E = fb.extrapolation[:, None]
    return np.block([[Ad, Bd @ ((1.0 + E) * fb.Ky) @ wheelset.C,
                      -Bd @ (E * fb.Ky) @ wheelset.C], [I, O, O], [O, I, O]])


def spectral_radius(wheelset: LinearSystem, fb: Feedback, h: float) -> float:
    """Largest ``|z|`` of :func:`step_matrix` (below 1: stable)."""
    return float(np.max(np.abs(np.linalg.eigvals(step_matrix(wheelset, fb, h)))))


@dataclass(frozen=True)
class StableStep:
    """Result of :func:`largest_stable_step`.

    Attributes
    ----------
    step : float
        Largest step found stable [s] (the bracket's lower end).
    unstable_step : float
        Smallest step found unstable [s] (the bracket's upper end).
    radius_at_step, radius_at_unstable : float
        Spectral radii there.
    """

    step: float
    unstable_step: float
    radius_at_step: float
    radius_at_unstable: float


def largest_stable_step(wheelset: LinearSystem, fb: Feedback, stable: float,
                        unstable: float, rtol: float = 1e-3) -> StableStep:
    """Bisection (geometric) for the stability boundary of the co-simulation between a
    stable and an unstable step [s], to ``rtol`` relative.

    ``rho(h) = 1`` is located where the spectral radius crosses one; the bracket must
    hold a stable ``stable`` and an unstable ``unstable`` step (checked).
    """
    lo, hi = float(stable), float(unstable)
    r_lo, r_hi = spectral_radius(wheelset, fb, lo), spectral_radius(wheelset, fb, hi)
    if not (r_lo < 1.0 <= r_hi):
        raise ValueError(f"largest_stable_step: expected a stable step {lo!r} and an "
                         f"unstable step {hi!r}, found spectral radii {r_lo:.6g}, {r_hi:.6g}")
    while hi / lo > 1.0 + rtol:
        mid = math.sqrt(lo * hi)
        r = spectral_radius(wheelset, fb, mid)
        if r < 1.0:
            lo, r_lo = mid, r
        else:
            hi, r_hi = mid, r
    return StableStep(lo, hi, r_lo, r_hi)


def excitation_samples(loop: Loop, h: float, steps: int) -> np.ndarray:
    """The excitation channels (:func:`wheelset.vehicle.coupled.excitation_channels`) as the
    contact and suspension FMUs compute them after each step, shape ``(steps + 1, r)``:
    row ``k`` at ``t_k = k h``, the travel distance summed step by step as the contact
    FMU sums it."""
    out = np.zeros((steps + 1, len(excitation_channels(loop))))
    for j, params in enumerate(loop.contacts.values()):
        rail, _ = track.contact_rail(params)
        speed = track.travel_speed(loop.omega, params.rolling_radius)
        s = np.zeros(steps + 1)
        distance = 0.0
        for k in range(1, steps + 1):
            distance += speed * h
            s[k] = distance
        t = np.arange(steps + 1) * h
        out[:, 4 * j:4 * j + 2] = rail.position(t, s)
        out[:, 4 * j + 2:4 * j + 4] = rail.chord(t, s, speed, params.rate_chord)
    first = 4 * len(loop.contacts)
    t = np.arange(steps + 1) * h
    for j, params in enumerate(loop.suspensions.values()):
        frame = track.suspension_frame(params)
        out[:, first + 6 * j:first + 6 * j + 3] = frame.position(t)
        out[:, first + 6 * j + 3:first + 6 * j + 6] = frame.rate(t)
    return out


@dataclass(frozen=True, eq=False)
class Trajectory:
    """Outputs of the implied discrete-time system after every step.

    Attributes
    ----------
    time : ndarray, shape (N,)
        ``t_k = k h``, k = 1..N [s].
    outputs : ndarray, shape (N, p)
        The wheelset's outputs ``y_k``.
    forces : ndarray, shape (N, m_f)
        The forces read after each step (:attr:`Feedback.force_names`).
    rail : ndarray, shape (N, r)
        The excitation channels (rails, then frames).
    """

    time: np.ndarray
    outputs: np.ndarray
    forces: np.ndarray
    rail: np.ndarray


def simulate(wheelset: LinearSystem, loop: Loop, h: float, steps: int,
             initial: str = "rail", order: str = "jacobi") -> Trajectory:
    """Run the implied discrete-time system (module docstring) for ``steps`` steps of
    ``h`` [s] from rest.

    Parameters
    ----------
    wheelset : LinearSystem
        The reduced model the FMU steps, at the loop's speed.
    loop : Loop
    h : float
        Communication step [s].
    steps : int
    initial : str
        ``"rail"`` (libcosim, OMSimulator) or ``"zero"`` (fmpy's SSP simulation).
    order : str
        ``"jacobi"`` (libcosim, fmpy) or ``"sorted"`` (OMSimulator), module docstring.
    """
    if initial not in INITIAL_CHOICES:
        raise ValueError(f"initial: expected one of {', '.join(INITIAL_CHOICES)}, "
                         f"found {initial!r}")
    if order not in ORDER_CHOICES:
        raise ValueError(f"order: expected one of {', '.join(ORDER_CHOICES)}, "
                         f"found {order!r}")
    fb = feedback(wheelset, loop)
    Ad, Bd = zoh(wheelset.A, wheelset.B, h, wheelset.ramps)
    C = wheelset.C
    # the inputs at a step's end: a ramped rail position has moved with its rate
    at_end = np.eye(Bd.shape[1]) + (0.0 if wheelset.ramps is None else h * wheelset.ramps)
    rail = excitation_samples(loop, h, steps)
    D = wheelset.D  # the contact's forces inside a wheelset cut at the suspension
    x = np.zeros(Ad.shape[0])
    y = C @ x
    rows = list(fb.rows)
    held = y.copy()  # what contact and suspension hold during the next step
    # the laws at the step's end with the inputs held over it, as the components
    # remember them for their extrapolation; before the first step, at its start
    end = fb.Ky @ held + fb.Kr @ rail[0]
    w = end if initial == "rail" else np.zeros(Bd.shape[1])
    outputs, forces = [], []
    for k in range(steps):
        x = Ad @ x + Bd @ w
        y_new = C @ x + D @ (at_end @ w)  # read after the step
        before, end = end, fb.Ky @ held + fb.Kr @ rail[k + 1]
        if order == "sorted":
            # the forces from the wheelset's new outputs (none of which the components
            # read depends on an input: feedback()); the outputs that do, the contact
            # forces of a wheelset with its contact inside, read after the new rail is set
            w = track.extrapolated(fb.Ky @ y_new + fb.Kr @ rail[k + 1], before,
                                   fb.extrapolation)
            y_new = C @ x + D @ w
        else:  # the forces read after step k: from the outputs held during it
            w = track.extrapolated(end, before, fb.extrapolation)
        held = y_new
        outputs.append(y_new)
        forces.append(w[rows])
    return Trajectory(h * np.arange(1, steps + 1), np.array(outputs), np.array(forces),
                      rail[1:])


def closed_loop_eigenvalues(wheelset: LinearSystem, loop: Loop) -> np.ndarray:
    """Eigenvalues of the wheelset closed with no delay [1/s, rad/s]."""
    return close_loop(wheelset, loop).eigenvalues()


def implied_eigenvalues(wheelset: LinearSystem, loop: Loop, h: float) -> np.ndarray:
    """Continuous-time eigenvalues ``log(z)/h`` of the co-simulation's step matrix."""
    z = np.linalg.eigvals(step_matrix(wheelset, feedback(wheelset, loop), h))
    z = z[np.abs(z) > 1e-300]
    return np.log(z.astype(complex)) / h


__all__ = ["Feedback", "StableStep", "Trajectory", "feedback",
           "implied_eigenvalues", "largest_stable_step", "simulate", "spectral_radius",
           "step_matrix"]
