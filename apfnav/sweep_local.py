"""The local execution backend: a pool of spawned worker processes.

Each worker is a ``multiprocessing`` process started with the ``spawn``
context (a fresh interpreter: no PyBullet client or other state inherited from
the driver) that runs one session per task and sends back its record. The pool
is hand-rolled rather than a ``ProcessPoolExecutor`` so that a worker that dies
(killed, segfault, out of memory) costs only its own run: the driver knows which
run the worker had, records it as failed with the worker's exit status, starts
a replacement and carries on.

Workers ignore SIGINT and SIGTERM: Ctrl-C (or a scheduler's SIGTERM to the
process group) is handled by the driver alone, which kills the workers (their
unfinished runs are simply not done, never recorded as failed) and re-raises
``KeyboardInterrupt``. A worker whose driver is gone exits at its next message.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from collections.abc import Callable, Iterable, Iterator
from multiprocessing import get_context
from multiprocessing.connection import Connection, wait
from typing import Any

from apfnav.sweep_run import execute_run, failed
from apfnav.sweep_spec import RunSpec

Task = Callable[[RunSpec, str, str], dict[str, Any]]


def _worker_main(conn: Connection, task: Task) -> None:
    """Worker loop: receive ``(spec, out_dir, exp_file)``, send the record; ``None`` ends."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    # tqdm's default lock is a multiprocessing semaphore registered with the driver's
    # resource tracker: a worker killed mid-run (or by Ctrl-C) would leave it behind and
    # the tracker warns of "leaked semaphore objects" at exit. A worker's session bar
    # is single-process: a thread lock does.
    from tqdm import tqdm
    tqdm.set_lock(threading.RLock())
    # the driver's stdout is the results table: worker chatter (PyBullet's banner) -> stderr
    sys.stdout.flush()
    os.dup2(2, 1)
    while True:
        try:
            job = conn.recv()
        except EOFError:
            return
        if job is None:
            return
        conn.send(task(*job))


def _describe_exit(code: int | None) -> str:
    if code is not None and code < 0:
        try:
            name = signal.Signals(-code).name
        except ValueError:
            name = f"signal {-code}"
        return f"worker process killed by {name}"
    return f"worker process exited with status {code} before returning a result"


class _Worker:
    def __init__(self, ctx: Any, task: Task) -> None:
        self.conn, child = ctx.Pipe(duplex=True)
        self.proc = ctx.Process(target=_worker_main, args=(child, task), daemon=True)
        self.proc.start()
        child.close()
        self.spec: RunSpec | None = None

    def stop(self) -> None:
        if self.proc.is_alive():
            self.proc.kill()  # workers ignore SIGINT and SIGTERM
        self.proc.join(5.0)
        self.conn.close()


def run_local(specs: Iterable[RunSpec], out_dir: str, exp_file: str, workers: int = 1,
              task: Task = execute_run) -> Iterator[dict[str, Any]]:
    """Run the specs on ``workers`` spawned processes; yield each record as it finishes.

    Parameters
    ----------
    specs: the runs to do (already filtered to those not done).
    out_dir: the sweep directory (each run writes ``out_dir/runs/<run_id>/``).
    exp_file: experiment file name used in error messages.
    workers: number of worker processes (>= 1).
    task: the function a worker calls per run (module-level, picklable by name);
        :func:`apfnav.sweep_run.execute_run` unless a caller substitutes one.

    A worker that dies mid-run yields a ``failed`` record with its exit status
    (negative: killed by that signal) and is replaced. On ``KeyboardInterrupt``
    (or the generator being closed) every worker is killed.
    """
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    ctx = get_context("spawn")
    queue = list(specs)[::-1]
    pool: list[_Worker] = []
    try:
        for _ in range(min(workers, len(queue))):
            pool.append(_Worker(ctx, task))
        for w in pool:
            if queue:
                w.spec = queue.pop()
                w.conn.send((w.spec, out_dir, exp_file))
        while any(w.spec is not None for w in pool):
            busy = [w for w in pool if w.spec is not None]
            ready = wait([w.conn for w in busy] + [w.proc.sentinel for w in busy])
            for w in busy:
                if w.conn not in ready and w.proc.sentinel not in ready:
                    continue
                rec = None
                if w.conn.poll():
                    try:
                        rec = w.conn.recv()
                    except (EOFError, OSError):
                        rec = None
                if rec is None:  # the worker died with this run
                    w.proc.join(5.0)
                    code = w.proc.exitcode
                    spec = w.spec
                    assert spec is not None
                    rec = failed(spec, out_dir, code if code is not None else -1,
                                 _describe_exit(code))
                    w.stop()
                    if not queue:  # nothing left for a replacement to do
                        pool.remove(w)
                        yield rec
                        continue
                    pool[pool.index(w)] = w = _Worker(ctx, task)
                w.spec = None
                if queue:
                    w.spec = queue.pop()
                    w.conn.send((w.spec, out_dir, exp_file))
                yield rec
        for w in pool:
            try:
                w.conn.send(None)
            except OSError:  # already gone
                continue
            w.proc.join(5.0)
    finally:
        for w in pool:
            w.stop()
