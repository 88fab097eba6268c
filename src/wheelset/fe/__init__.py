"""The finite-element analysis of the wheelset.

Pipeline: :mod:`.model` (the model file) -> :mod:`.elements` (element matrices, pure
functions) -> :mod:`.assembly` (mesh, global matrices) -> :mod:`.eigen` and
:mod:`.campbell` (complex eigen-analysis over speed; :mod:`.continuation` follows the
stability threshold) -> :mod:`.paper` (the paper's tables).  :mod:`.ports` names where
forces enter the wheelset and what it outputs there (contact points, bearings): the
modal reduction keeps exactly those, so the ports belong to the finite-element model.

Nothing here knows of the reduced model, the FMU or the vehicle.
"""
