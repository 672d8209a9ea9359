"""Run ``python -m <module> ARGS`` commands in processes forked from one that has already imported them.

Every ``lerobot-train`` run starts by importing LeRobot, torch, torchvision and accelerate: ~9 CPU-seconds on a
2-core machine, longer than a short BC run itself. ``lerobot-roman run`` trains the ROMAN chain as eight
consecutive lerobot-train runs, so it starts them through a :class:`WarmLauncher`: a multiprocessing
``forkserver`` that imports those modules once, then forks one fresh process per command. Each child runs its
module exactly as ``python -m`` would (``runpy``, ``__name__ == "__main__"``, ``sys.argv`` set), with stdout and
stderr going to its log file, so a run is the same lerobot-train run as on the command line, only without the
import time. (The child is a fresh process: nothing leaks from one run into the next.)
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path

# Imported once in the fork server; a module that fails to import there is simply imported by the child instead.
PRELOAD = (
    "torch",
    "lerobot.scripts.lerobot_train",
    "lerobot_roman.policies.roman_moe",
    "lerobot_roman.cli",
)

_started = False


def _child(module: str, argv: list[str], log: str, env: dict[str, str]) -> None:
    os.environ.update(env)
    fd = os.open(log, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    os.close(fd)
    sys.stdout = open(1, "w", buffering=1, closefd=False)  # noqa: SIM115
    sys.stderr = open(2, "w", buffering=1, closefd=False)  # noqa: SIM115
    if env.get("OMP_NUM_THREADS") == "1":
        import torch

        torch.set_num_threads(1)
    import runpy
    import warnings

    warnings.filterwarnings("ignore", message=".*found in sys.modules", category=RuntimeWarning)
    sys.argv = [module, *argv]
    runpy.run_module(module, run_name="__main__", alter_sys=True)


class WarmProcess:
    """The part of :class:`subprocess.Popen` the pipeline uses: ``wait``, ``poll``, ``terminate``, ``kill``."""

    def __init__(self, proc):
        self._proc = proc

    @property
    def pid(self) -> int:
        return self._proc.pid

    def wait(self, timeout: float | None = None) -> int | None:
        self._proc.join(timeout)
        return self._proc.exitcode

    def poll(self) -> int | None:
        return self._proc.exitcode

    def terminate(self) -> None:
        self._proc.terminate()

    def kill(self) -> None:
        self._proc.kill()


def python_module(cmd: Sequence[str]) -> tuple[str, list[str]] | None:
    """``[sys.executable, "-m", module, *argv]`` -> ``(module, argv)``; None for any other command."""
    if len(cmd) >= 3 and cmd[0] == sys.executable and cmd[1] == "-m":
        return cmd[2], list(cmd[3:])
    return None


class WarmLauncher:
    """Starts ``python -m`` commands as children of a fork server that preloaded :data:`PRELOAD`.

    ``env`` is the children's environment; it is also the fork server's while it starts, so that libraries that
    read their settings at import time (OpenMP's ``OMP_NUM_THREADS``) see it.
    """

    def __init__(self, env: Mapping[str, str] | None = None):
        self.env = dict(os.environ if env is None else env)
        self.ctx = mp.get_context("forkserver")

    def _ensure_server(self) -> None:
        global _started
        if _started:
            return
        from multiprocessing import forkserver

        self.ctx.set_forkserver_preload(list(PRELOAD))
        with _environ(self.env):
            forkserver.ensure_running()
        _started = True

    def start(self, cmd: Sequence[str], log: Path) -> WarmProcess:
        """Start ``cmd`` (which must be a ``python -m`` command, see :func:`python_module`), output to ``log``."""
        parsed = python_module(cmd)
        if parsed is None:
            raise ValueError(f"not a `{sys.executable} -m <module>` command: {list(cmd)}")
        self._ensure_server()
        proc = self.ctx.Process(target=_child, args=(parsed[0], parsed[1], str(log), self.env), daemon=False)
        proc.start()
        return WarmProcess(proc)


@contextlib.contextmanager
def _environ(env: Mapping[str, str]):
    saved = dict(os.environ)
    os.environ.clear()
    os.environ.update(env)
    try:
        yield
    finally:
        os.environ.clear()
        os.environ.update(saved)
