"""Distributed experiment sweeps on Dask (optional: ``pip install torch-explore[distributed]``).

The work of an experiment is split into batches of trials (``batch_size`` trials of one case);
each batch runs in lockstep on one worker (:func:`torch_explore.experiments.run_batch_rows`)
and returns its rows, which the client writes to ``results.csv`` / ``steps.csv`` as each batch
arrives. Batches depend on their arguments only, so the rows are the same in-process, on a local
cluster and on a remote scheduler (up to order and the timing column). A worker that dies
mid-batch loses nothing: the scheduler runs the batch again elsewhere, and since rows are
written only when a batch's result arrives at the client, no trial is written twice. Resuming
works as in-process: finished trials are read from ``results.csv`` and not submitted again.

Point the command at a cluster with ``torch-explore experiment ... --scheduler
tcp://host:8786`` (workers must have torch_explore installed), or start a local one with
``--workers N``.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable, Sequence

from torch_explore.exceptions import ConfigurationError

__all__ = ["connect", "run_on_client"]


def _task(work: Callable, *args):
    import torch

    torch.set_num_threads(1)  # one core per worker process
    return work(*args)


def connect(scheduler: str | None = None, workers: int | None = None):
    """A ``(client, cluster)`` pair: a remote scheduler, or a local cluster of worker processes.

    Args:
        scheduler: a scheduler address like ``tcp://host:8786``.
        workers: start a local cluster of this many single-threaded worker processes on
            127.0.0.1 instead.

    Raises:
        ConfigurationError: dask is not installed, both or neither argument is given, or
            ``workers`` < 1.
    """
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise ConfigurationError(
            "distributed runs need dask: pip install 'torch-explore[distributed]'"
        ) from None
    if (scheduler is None) == (workers is None):
        raise ConfigurationError("give either a scheduler address or a number of workers")
    if scheduler is not None:
        try:
            return Client(scheduler, timeout=30), None
        except (ValueError, OSError, TimeoutError) as err:
            raise ConfigurationError(
                f"--scheduler {scheduler!r}: cannot connect (want an address like "
                f"tcp://host:8786): {err}"
            ) from None
    if workers < 1:
        raise ConfigurationError(f"--workers must be at least 1, got {workers}")
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           host="127.0.0.1", dashboard_address=None)  # fmt: skip
    return Client(cluster), cluster


def run_on_client(
    client,
    work: Callable[..., list[tuple[dict, list[dict]]]],
    batches: Sequence[tuple],
    write: Callable[[dict, list[dict]], None],
    key: Callable[[dict], Hashable],
    done: set,
    progress: Callable[[int], None] | None = None,
) -> int:
    """Run ``work(*args)`` for every ``args`` of ``batches`` on the client's workers and write
    each returned ``(result row, step rows)`` as its batch arrives; return the rows written.

    The experiment runner (:func:`torch_explore.experiments.run_experiment`) passes its batch
    function and writer: this module knows nothing of experiments (dependencies point one way).

    Args:
        client: a ``dask.distributed.Client``.
        work: the batch function, importable on the workers (it is pickled by reference).
        batches: the arguments of each call.
        write: ``write(result_row, step_rows)`` appends one finished trial.
        key: a row's identity; rows whose key is in ``done`` are never written (twice).
        done: the keys written so far, updated.
        progress: called with 1 per written row.
    """
    from dask.distributed import as_completed

    futures = [client.submit(_task, work, *args, pure=False) for args in batches]
    new = 0
    for future in as_completed(futures):
        for result_row, step_rows in future.result():
            k = key(result_row)
            if k in done:  # never written twice, whatever the scheduler did
                continue
            write(result_row, step_rows)
            done.add(k)
            new += 1
            if progress is not None:
                progress(1)
    return new
