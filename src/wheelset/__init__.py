"""Finite-element model of a rotating railway wheelset, its modal reduction and FMU.

The pipeline runs one way: :mod:`~wheelset.fe.model` (model file) ->
:mod:`~wheelset.fe.assembly` (mesh, global matrices) -> :mod:`~wheelset.fe.eigen` and
:mod:`~wheelset.fe.campbell` (complex eigen-analysis over speed) ->
:mod:`~wheelset.reduction` (speed-affine state-space model) -> the FMU.
"""

__version__ = "0.1.0"
