"""The Ray execution backend: each run is one Ray task.

``ray.init(address=...)`` joins an existing cluster (``--ray-address`` or the
``RAY_ADDRESS`` environment variable) or starts a local instance when neither
is given. A task runs :func:`apfnav.sweep_run.execute_run`, which builds the
session's own PyBullet client inside the task and disconnects it at the end (a
client made in the driver would arrive disconnected in the worker, and Ray
reuses worker processes). The task writes its run directory where it runs and
returns its record (summary included); the driver writes ``summary.json`` /
``failure.json`` from the record when the worker's files are not visible to it
(workers on other machines without a shared disk).

A task that raises inside Ray or whose worker process dies becomes a ``failed``
record (tasks are not retried: ``max_retries=0``); Ctrl-C cancels the pending
tasks and shuts Ray down.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator
from typing import Any

from apfnav.errors import InputError
from apfnav.sweep_run import EXIT_INTERNAL, execute_run, failed, write_returned
from apfnav.sweep_spec import RunSpec


def _import_ray():
    try:
        import ray
    except ImportError:
        raise InputError("--backend ray needs Ray: pip install 'apfnav[ray]'") from None
    return ray


def run_ray(specs: Iterable[RunSpec], out_dir: str, exp_file: str, workers: int = 1,
            address: str | None = None) -> Iterator[dict[str, Any]]:
    """Run the specs as Ray tasks (at most ``workers`` in flight); yield records as they finish.

    Parameters
    ----------
    address: cluster address; ``None`` -> ``$RAY_ADDRESS``, else a local instance
        with ``workers`` CPUs and no dashboard.

    Ray is shut down at the end only if this call started it.
    """
    ray = _import_ray()
    specs = list(specs)
    if not specs:
        return
    address = address or os.environ.get("RAY_ADDRESS") or None
    started = False
    if not ray.is_initialized():
        try:
            if address:
                ray.init(address=address, log_to_driver=False)
            else:
                ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
        except Exception as exc:  # noqa: BLE001 - Ray raises plain Exception / ConnectionError
            ray.shutdown()
            where = f"join the Ray cluster at {address}" if address else "start a local Ray"
            raise InputError(f"--backend ray: cannot {where}: {exc}") from None
        started = True
    remote = ray.remote(num_cpus=1, max_retries=0)(execute_run)
    queue = specs[::-1]
    pending: dict[Any, RunSpec] = {}
    try:
        while queue or pending:
            while queue and len(pending) < workers:
                spec = queue.pop()
                pending[remote.remote(spec, out_dir, exp_file)] = spec
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                spec = pending.pop(ref)
                try:
                    rec = ray.get(ref)
                    write_returned(rec, out_dir)
                except Exception as exc:  # noqa: BLE001 - worker died / task error
                    rec = failed(spec, out_dir, EXIT_INTERNAL,
                                 f"ray task failed: {type(exc).__name__}: {exc}")
                yield rec
    finally:
        for ref in pending:
            ray.cancel(ref, force=True)
        if started:
            ray.shutdown()
