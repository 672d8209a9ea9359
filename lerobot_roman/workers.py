"""Worker processes: run module-level functions in fresh single-threaded ``python`` processes, one job at a time.

:func:`make_executor` returns an executor with ``submit(fn, *args) -> concurrent.futures.Future`` and
``shutdown(kill=False)``: a :class:`WorkerPool` of ``n`` processes, or for one worker an :class:`InlineExecutor`
that runs each job at once in the calling process (the same code path, no process)::

    from lerobot_roman.workers import make_executor

    executor, n = make_executor(workers, len(jobs), preload=("lerobot_roman.env.lab_env",))
    try:
        futures = [executor.submit(run_episode, task, seed) for task, seed in jobs]
        results = [f.result() for f in futures]
    except BaseException:
        executor.shutdown(kill=True)  # stop the workers at once
        raise
    executor.shutdown()  # after their current job

A job travels as ``(fn.__module__, fn.__qualname__, args)``: ``fn`` must be importable under that name in a fresh
process (a module-level function), and its arguments and result must pickle. An exception in a worker comes back
as a :class:`WorkerError` holding the worker's traceback; the worker lives on for the next job.

Why not :mod:`multiprocessing`: its spawn and forkserver workers re-run the caller's ``__main__`` (a script's
top-level imports, or the whole script without an ``if __name__ == "__main__"`` guard) and fail from stdin; fork
copies a process that may already run torch's threads. These workers import only this module and the ``preload``
modules before their first job, run single-threaded (:data:`THREAD_ENV`), ignore Ctrl-C (the caller stops them)
and talk pickle over their stdin and a private copy of their stdout (anything a job prints goes to stderr), so no
``if __name__ == "__main__"`` guard is needed around a call.

Every process pool of the project is one of these: the demonstration generator's, ``eval-table``'s, the main job's
BC lanes. The one exception is stage 2's environments, which are Stable-Baselines3's own ``SubprocVecEnv``
(``lerobot_roman.rl.hybrid``): SB3's PPO steps a ``VecEnv``, whose pipe protocol that class implements.
"""

from __future__ import annotations

import concurrent.futures as cf
import os
import pickle
import queue
import subprocess
import sys
import threading
from collections.abc import Sequence
from pathlib import Path

THREAD_ENV = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}  # set in every worker


class WorkerError(RuntimeError):
    """A job raised in a worker process (the message holds the worker's traceback), or a worker died."""


def default_workers(cap: int = 8) -> int:
    """The usable cores (this process's CPU affinity), at least 1 and at most ``cap``."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        cores = os.cpu_count() or 1
    return max(1, min(cap, cores))


class _ShutsDownOnExit:
    """``with executor:`` shuts it down on the way out: the workers finish their jobs, or on an error (a kill
    arrives as an exception) they are killed, so none keeps writing into folders a resumed run will redo."""

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.shutdown(kill=exc_type is not None)


class InlineExecutor(_ShutsDownOnExit):
    """One worker: run each job immediately in this process (same interface, no pool)."""

    def submit(self, fn, *args) -> cf.Future:
        fut: cf.Future = cf.Future()
        try:
            fut.set_result(fn(*args))
        except Exception as e:  # handed to the caller through the future, as a pool would
            fut.set_exception(e)
        return fut

    def shutdown(self, kill: bool = False) -> None:
        pass


class WorkerPool(_ShutsDownOnExit):
    """``n`` fresh ``python`` processes running :func:`worker_loop`, fed one job at a time; ``submit`` → Future.

    ``preload``: modules each worker imports before its first job (e.g. the simulator), so that the workers start
    them while the caller does other work. ``what`` names the workers in the error raised when one dies.
    """

    def __init__(self, n: int, preload: Sequence[str] = (), what: str = "worker"):
        import lerobot_roman

        pkg_parent = str(Path(lerobot_roman.__file__).resolve().parent.parent)
        code = (
            f"import sys; sys.path.insert(0, {pkg_parent!r}); "
            f"from lerobot_roman.workers import worker_loop; worker_loop({tuple(preload)!r})"
        )
        env = {**os.environ, **THREAD_ENV}
        self._what = what
        self._jobs: queue.SimpleQueue = queue.SimpleQueue()
        self._procs = [
            subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=env)
            for _ in range(n)
        ]
        self._threads = [threading.Thread(target=self._serve, args=(p,), daemon=True) for p in self._procs]
        for t in self._threads:
            t.start()

    def submit(self, fn, *args) -> cf.Future:
        fut: cf.Future = cf.Future()
        self._jobs.put((fut, (fn.__module__, fn.__qualname__, args)))
        return fut

    def _serve(self, proc) -> None:
        while True:
            item = self._jobs.get()
            if item is None:
                break
            fut, job = item
            if not fut.set_running_or_notify_cancel():
                continue
            try:
                pickle.dump(job, proc.stdin, protocol=pickle.HIGHEST_PROTOCOL)
                proc.stdin.flush()
                ok, value = pickle.load(proc.stdout)
            except (EOFError, OSError, pickle.UnpicklingError) as e:
                code = proc.poll()
                fut.set_exception(WorkerError(f"a {self._what} process died (exit code {code}): {e!r}"))
                break
            if ok:
                fut.set_result(value)
            else:
                fut.set_exception(WorkerError(value))
        try:
            proc.stdin.close()
        except OSError:
            pass

    def shutdown(self, kill: bool = False) -> None:
        """Cancel the queued jobs; then stop the workers after their current job, or at once with ``kill``."""
        while True:
            try:
                item = self._jobs.get_nowait()
            except queue.Empty:
                break
            if item is not None:
                item[0].cancel()
        for _ in self._threads:
            self._jobs.put(None)
        if kill:
            for p in self._procs:
                p.kill()
        for t in self._threads:
            t.join()
        for p in self._procs:
            p.wait()
            if p.stdout:
                p.stdout.close()


def worker_loop(preload: Sequence[str] = ()) -> None:
    """Body of a :class:`WorkerPool` process: read ``(module, function, args)``, reply ``(ok, result | traceback)``."""
    import importlib
    import signal
    import traceback

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for module in preload:
        importlib.import_module(module)

    out = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)  # stray prints from the job's code must not corrupt the reply stream
    sys.stdout = sys.stderr
    inp = sys.stdin.buffer
    while True:
        try:
            module, name, args = pickle.load(inp)
        except EOFError:
            return
        try:
            fn = importlib.import_module(module)
            for part in name.split("."):
                fn = getattr(fn, part)
            reply = (True, fn(*args))
        except Exception:  # noqa: BLE001 - sent to the caller, which raises it
            reply = (False, f"{name}{args!r} raised in a worker process:\n{traceback.format_exc()}")
        pickle.dump(reply, out, protocol=pickle.HIGHEST_PROTOCOL)
        out.flush()


def make_executor(workers: int, n_jobs: int, preload: Sequence[str] = (), what: str = "worker"):
    """``(executor, n)``: a :class:`WorkerPool` of ``n = min(workers, n_jobs)`` processes, or an
    :class:`InlineExecutor` (``n = 1``) when that is 1 or less."""
    n = max(1, min(workers, n_jobs))
    if n == 1:
        return InlineExecutor(), 1
    return WorkerPool(n, preload, what), n
