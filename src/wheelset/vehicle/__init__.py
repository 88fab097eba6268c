"""The wheelset in a vehicle: track, wheel-rail contact and suspension, their FMUs, the
closed loop co-simulated and its monolithic reference, and hunting.

:mod:`.track` (contact and suspension laws, rail excitation; shipped inside the
component FMUs) -> :mod:`.components` (the contact and suspension FMUs) and
:mod:`.coupled` (the monolithic coupled model, the reference) -> :mod:`.system` (the
system description file, its SSP package, the two co-simulation masters) ->
:mod:`.cosim` and :mod:`.coupling_study` (what the loop's co-simulation computes, and
its convergence) and :mod:`.hunting` (the rolling wheelset's critical speed).
"""
