"""The one pool of worker processes of viaopt: the optimizer's candidates and the calibration's
Jacobian columns are evaluated on it.

A :class:`WorkerPool` holds ``workers`` processes that each carry a copy of one *state* (the
optimizer's motion problem, the calibration's start file and rows) and one function, given once when
they start and never sent again.  :meth:`WorkerPool.map` evaluates ``fn(state, item)`` for many items:
the items are cut into contiguous chunks, one per idle worker, and the values come back in the items'
order.  A value is a function of its item and the state alone, so the results (and the evaluation
counts of a caller that caches them) do not depend on the number of workers.

- The processes are forked where the platform can (:data:`FORK`: the state is inherited, not pickled,
  so a problem holding locks or a planner object of the caller's goes as it is); elsewhere they are
  started by the platform's default method and the state and the function must pickle.
- Every worker runs its linear algebra on one BLAS thread (:func:`viaopt._threads.pin_blas_threads`):
  its values are those of the calling process, bit for bit.
- Workers ignore Ctrl-C: the calling process decides (it cancels its waits and closes the pool).

Why not :class:`concurrent.futures.ProcessPoolExecutor`: each worker has a pipe of its own and the
calling thread sends and receives itself, with no feeder, manager or result thread in the calling
process competing with the optimizer's solver threads for the interpreter.  Measured on 2 cores
(8 points per call, as a gradient of one via-point sends): 0.7–1.5 ms of overhead per call against
1.3–3.9 ms for the executor, half its CPU time in the calling process, and 5–8 % less wall time with
2 ms of work per point; ``benchmarks/optimize.py`` ran 44–57 s on the executor's 48–67 s, alternated
on a loaded machine.
"""

from __future__ import annotations

import multiprocessing as mp
import queue
import threading
from typing import Any, Callable, Sequence

import numpy as np

#: worker processes are forked (the state inherited, not pickled) on this platform
FORK = "fork" in mp.get_all_start_methods()


class Cancelled(RuntimeError):
    """A wait of :meth:`WorkerPool.map` ended because its ``cancelled`` event was set."""


def _worker_loop(conn, state, fn: Callable[[Any, Any], Any]) -> None:
    """A worker process: evaluate ``fn(state, item)`` for the chunks of items its pipe brings, answer
    ``(True, values)`` or ``(False, exception)``, until ``None`` or the pipe closes."""
    import signal

    from ._threads import pin_blas_threads

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    pin_blas_threads()
    try:
        while True:
            try:
                chunk = conn.recv()
            except EOFError:
                return
            if chunk is None:
                return
            try:
                answer = (True, [fn(state, item) for item in chunk])
            except BaseException as exc:  # a bug in fn (a planner's, say): raised in the caller
                answer = (False, exc)
            try:
                conn.send(answer)
            except Exception as exc:  # an exception that does not pickle
                conn.send((False, RuntimeError(f"{type(answer[1]).__name__}: {answer[1]} ({exc})")))
    finally:
        conn.close()


class WorkerPool:
    """``workers`` processes evaluating ``fn(state, item)``, each on a pipe of its own.

    A calling thread takes every worker that is idle (waiting for the first if none is), splits its
    items into that many contiguous chunks, sends them and collects the answers, so concurrent callers
    share the workers without a scheduler; a thread holds workers only while it waits for their
    answers, so it cannot deadlock another.  A wait cancelled mid-way leaves its workers' answers
    unread: the next user of such a worker reads and drops them first.  A worker that dies is reported
    once (RuntimeError) and given no more work; the others go on.

    Parameters
    ----------
    workers : int
        Number of processes (≥ 1), all started here (before the caller starts threads of its own).
    state : object
        Given to every worker once, at its start.
    fn : callable(state, item) -> value
        What a worker evaluates (module-level where the processes are not forked).

    Use as a context manager, or call :meth:`close`.
    """

    def __init__(self, workers: int, state, fn: Callable[[Any, Any], Any]):
        ctx = mp.get_context("fork") if FORK else mp.get_context()
        self._idle: queue.Queue = queue.Queue()
        self._procs: list = []
        self._conns: list = []
        self._alive = 0  # workers not known to have ended
        self._lock = threading.Lock()
        try:
            for _ in range(int(workers)):
                mine, theirs = ctx.Pipe()
                proc = ctx.Process(target=_worker_loop, args=(theirs, state, fn), daemon=True)
                proc.start()
                theirs.close()
                self._procs.append(proc)
                self._conns.append(mine)
                self._alive += 1
                self._idle.put([mine, 0, True])  # (pipe, answers not read yet, alive)
        except BaseException:
            self.close()
            raise

    def __enter__(self) -> WorkerPool:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _take(self, cancelled: threading.Event | None) -> list:
        free = []
        while not free:
            if self._alive == 0:
                raise RuntimeError("every worker process has ended")
            try:
                free.append(self._idle.get(timeout=0.05))
            except queue.Empty:
                if cancelled is not None and cancelled.is_set():
                    raise Cancelled("cancelled") from None
        while True:
            try:
                free.append(self._idle.get_nowait())
            except queue.Empty:
                return free

    def _give_back(self, slots) -> None:
        """Return the slots to the idle ones; a dead worker's is dropped (the others go on)."""
        for slot in slots:
            if slot[2]:
                self._idle.put(slot)
            else:
                with self._lock:
                    self._alive -= 1

    @staticmethod
    def _receive(slot, cancelled: threading.Event | None):
        conn = slot[0]
        while True:
            while not conn.poll(0.05):
                if cancelled is not None and cancelled.is_set():
                    raise Cancelled("cancelled")
            try:
                ok, value = conn.recv()
            except (EOFError, OSError):
                slot[2] = False  # not given out again
                raise RuntimeError("a worker process ended unexpectedly") from None
            if slot[1] > 0:  # a cancelled wait's answer
                slot[1] -= 1
                continue
            if not ok:
                raise value
            return value

    def map(self, items: Sequence, cancelled: threading.Event | None = None) -> list:
        """``[fn(state, item) for item in items]``, evaluated on the idle workers.  Safe to call from
        several threads at once; a wait ends with :class:`Cancelled` once ``cancelled`` is set."""
        if not items:
            return []
        slots = self._take(cancelled)
        k = min(len(slots), len(items))
        self._give_back(slots[k:])
        slots = slots[:k]
        bounds = np.linspace(0, len(items), k + 1).round().astype(int)
        sent = []
        try:
            for slot, a, b in zip(slots, bounds[:-1], bounds[1:]):
                slot[0].send(list(items[a:b]))
                slot[1] += 1
                sent.append(slot)
            out: list = []
            for slot in sent:
                slot[1] -= 1  # this answer is ours: read it
                try:
                    out += self._receive(slot, cancelled)
                except Cancelled:
                    slot[1] += 1
                    raise
            return out
        except (BrokenPipeError, ConnectionResetError):  # a send to a worker that has ended
            for slot in slots:
                if slot[0].closed or not self._procs[self._conns.index(slot[0])].is_alive():
                    slot[2] = False
            raise RuntimeError("a worker process ended unexpectedly") from None
        finally:
            self._give_back(slots)

    def close(self) -> None:
        """End the workers (one still busy after half a second is terminated)."""
        for conn in self._conns:
            try:
                conn.send(None)
            except (OSError, ValueError):
                pass
        for proc in self._procs:
            proc.join(timeout=0.5)
            if proc.is_alive():
                proc.terminate()
                proc.join()
        for conn in self._conns:
            conn.close()
