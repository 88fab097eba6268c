"""The ``wheelset`` command line: thin, for people and for scripts (``--json``).

Every subcommand loads a model file, calls the library and prints a table or JSON.
Errors in the model file or the request print one clear message, ``wheelset COMMAND:
error: ...``, and exit 2 (:mod:`wheelset.commandline`); progress goes to stderr when it
is a terminal (``--quiet``: never).

One module per command group: :mod:`.analysis` (mesh, modes, campbell, shapes, paper),
:mod:`.reduce`, :mod:`.sweep`, :mod:`.system`, :mod:`.hunting`; :mod:`.main` puts them
together (``wheelset = wheelset.cli:main``; ``python -m wheelset.cli``).
"""

from .main import main

__all__ = ["main"]
