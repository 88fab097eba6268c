"""Finite-element model of a rotating railway wheelset, its modal reduction and FMU.

The pipeline runs one way: :mod:`~wheelset.model` (model file) ->
:mod:`~wheelset.assembly` (mesh, global matrices) -> :mod:`~wheelset.eigen` and
:mod:`~wheelset.campbell` (complex eigen-analysis over speed) ->
:mod:`~wheelset.reduction` (speed-affine state-space model) -> the FMU.
"""

__version__ = "0.1.0"
