"""The package's exceptions.  Each subclasses the built-in one it refines.

One more lives beside the file format it guards:
:class:`wheelset.reduction.statespace.StateSpaceFileError` (that module is shipped alone
inside the FMU and may import no other module of the package; this module, below every
stage, imports none above it).
"""

from __future__ import annotations


class ModelError(ValueError):
    """A model file, or a model given in memory, is invalid.

    ``problems`` holds every problem found, each starting with its key path.
    """

    def __init__(self, message: str, problems: tuple[str, ...] = ()):
        super().__init__(message)
        self.problems = problems


class FrameError(ValueError):
    """An analysis was asked for in a frame where the model is not time-invariant."""


class ReductionError(ValueError):
    """A modal reduction request that cannot be met (bad mode count, no ports...)."""


class EigenSolverError(ArithmeticError):
    """The eigen-solver did not converge with the numerical parameters it was given."""


class FmuBuildError(RuntimeError):
    """An FMU could not be built, or its model description does not validate."""
