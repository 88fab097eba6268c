"""Running a study: serially in this process, or on a dask.distributed cluster.

One task per variant.  Variants that differ only in entries the assembled matrices do
not depend on (damping, speed range: :func:`~.structure_hash`) share
one assembly: a task of its own, whose result dask hands to each of them.  Results are
stored as they arrive (:class:`wheelset.studies.store.ResultStore`); a run over a folder
that holds some computes only the rest.

What survives what:

- A variant that fails (invalid model, solver error) is a row with its error.
- A killed worker: dask runs its tasks again on another worker (up to its
  ``distributed.scheduler.allowed-failures``); a task that has killed that many workers
  is reported lost and left for the next run.
- Ctrl-C, a lost scheduler, a defect in the code: the rows that arrived are flushed
  before the exception leaves :func:`run_sweep`, and the next run computes the rest.
  Killed outright (SIGKILL), the process loses the rows of its unwritten chunk at most.
"""

from __future__ import annotations

import contextlib
import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from ..progress import bar
from .evaluate import assemble_data, run_variant
from .study import Study
from .store import ResultStore, row


@dataclass(frozen=True)
class RunOptions:
    """Choices of a sweep run.

    Attributes
    ----------
    fmt : {"parquet", "csv"}
        Format of the chunks and the merged table.
    chunk_rows : int
        Rows a chunk holds before it is written.
    flush_seconds : float
        Longest time a computed row waits in memory [s].
    progress : bool
        Draw a progress bar on stderr (:mod:`wheelset.progress`; the command draws it
        when stderr is a terminal).
    """

    fmt: str = "parquet"
    chunk_rows: int = 16
    flush_seconds: float = 10.0
    progress: bool = False


@dataclass(frozen=True)
class SweepOutcome:
    """What a run left in its folder.

    Attributes
    ----------
    table : pyarrow.Table
        Every stored variant of the study, in design order.
    path : Path
        The merged table's file.
    variants : int
        Variants in the design.
    computed : int
        Variants computed by this run.
    lost : tuple of int
        Variants whose task was lost (it killed too many workers); missing, for a next run.
    """

    table: object
    path: Path
    variants: int
    computed: int
    lost: tuple[int, ...] = ()

    @property
    def missing(self) -> int:
        return self.variants - self.table.num_rows

    @property
    def failed(self) -> int:
        return sum(s != "ok" for s in self.table["status"].to_pylist())


def run_sweep(study: Study, folder: str | Path, client=None,
              options: RunOptions = RunOptions(),
              on_result: Callable[[int], None] | None = None) -> SweepOutcome:
    """Compute the variants of ``study`` that ``folder`` does not hold yet.

    Parameters
    ----------
    study : Study
    folder : str or Path
        Output folder (see :mod:`wheelset.studies.store`).
    client : distributed.Client, optional
        Run on its cluster; in this process, one variant after another, without.
    options : RunOptions
    on_result : callable, optional
        Called with the count of variants this run has computed so far, after each.
    """
    variants = study.variants()
    store = ResultStore(folder, study, options.fmt, options.chunk_rows, options.flush_seconds)
    done = store.done()
    pending = [v for v in variants if v.hash not in done]
    counts: dict[str, int] = {}
    for v in pending:
        counts[v.structure] = counts.get(v.structure, 0) + 1
    shared = {s for s, n in counts.items() if n > 1}
    shown = bar(total=len(variants), initial=len(variants) - len(pending), desc="sweep",
                unit="variant", enabled=options.progress, smoothing=0.1)
    computed, lost = 0, []

    def store_one(variant, record):
        nonlocal computed
        store.add(row(variant, record, study))
        computed += 1
        shown.update()
        if on_result is not None:
            on_result(computed)

    try:
        if client is None:
            matrices = {}
            for v in pending:
                if v.structure in shared and v.structure not in matrices:
                    matrices[v.structure] = assemble_data(v.data)
                store_one(v, run_variant(v.data, study.quantities, matrices.get(v.structure),
                                         _source(study, v)))
        else:
            lost = _run_distributed(client, study, pending, shared, store_one)
    finally:
        shown.close()
        store.flush()
        table, path = store.merge(variants)
    return SweepOutcome(table=table, path=path, variants=len(variants), computed=computed,
                        lost=tuple(lost))


def _source(study: Study, variant) -> str:
    return f"{study.source}, variant {variant.index}"


def _run_distributed(client, study: Study, pending, shared, store_one) -> list[int]:
    from distributed import as_completed
    from distributed.scheduler import KilledWorker

    assemblies = {}
    futures = {}
    for v in pending:
        matrices = None
        if v.structure in shared:
            if v.structure not in assemblies:
                assemblies[v.structure] = client.submit(
                    assemble_data, v.data, key=f"wheelset-assembly-{v.structure}")
            matrices = assemblies[v.structure]
        future = client.submit(run_variant, v.data, study.quantities, matrices,
                               _source(study, v),
                               key=f"wheelset-variant-{v.index}-{v.hash[:20]}")
        futures[future.key] = (future, v)
    lost = []
    try:
        for future in as_completed([f for f, _ in futures.values()]):
            _, variant = futures.pop(future.key)
            try:
                record = future.result()
            except KilledWorker:
                lost.append(variant.index)
                continue
            finally:
                future.release()
            store_one(variant, record)
    finally:
        remaining = [f for f, _ in futures.values()] + list(assemblies.values())
        with contextlib.suppress(Exception):  # a lost scheduler cannot cancel anything
            client.cancel(remaining)
    return lost


@contextlib.contextmanager
def cluster_client(scheduler: str | None = None, workers: int = 2):
    """A ``distributed.Client``: of the cluster at ``scheduler`` (``tcp://host:port``), or
    of a new ``LocalCluster`` of ``workers`` single-threaded processes, closed on exit."""
    from distributed import Client, LocalCluster

    if scheduler is not None:
        with Client(scheduler, timeout="30s") as client:
            yield client
        return
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                      dashboard_address=None, silence_logs=logging.ERROR) as cluster, \
            Client(cluster) as client:
        yield client
