"""Scripted demonstrations as LeRobotDatasets (v3.0): ``lerobot-roman demos``.

The ROMAN paper trains each expert by behavioural cloning on 20 demonstrations of its skill, and the gating network
(the Manipulation Network, MN) on demonstrations of the scenarios ``S1``..``S7`` labelled with the expert the
operator chose at every step. This module produces both kinds with the lab's scripted demonstrator
(:mod:`lerobot_roman.env.oracle`)::

    # one dataset per skill, 20 episodes each, in demos/skills/<skill>/
    lerobot-roman demos --skill all --episodes 20 --root demos/skills
    # one skill, with 1 cm observation noise, pushed to the Hub
    lerobot-roman demos --skill pick_place --episodes 20 --noise-cm 1.0 --root demos/pick_place_n1 \\
        --repo-id you/roman_pick_place_n1 --push
    # the gating network's dataset: 6 episodes of each scenario S1..S7
    lerobot-roman demos --scenarios S1..S7 --per-scenario 6 --root demos/gating
    # both at once (one worker pool): demos/<skill>/ and demos/gating/
    lerobot-roman demos --skill all --episodes 20 --scenarios all --per-scenario 6 --root demos

From Python: :func:`generate_skill_dataset`, :func:`generate_gating_dataset`, :func:`generate_skill_datasets`
(several skills, one folder each) and :func:`generate_demo_set` (skills and gating together); each returns a
report (a dict, see :func:`generate_skill_dataset`).

Dataset contract
----------------
| feature | dtype | shape | names |
|---|---|---|---|
| ``observation.state`` | float32 | (9,) | :data:`lerobot_roman.spec.PROPRIO_NAMES` |
| ``observation.environment_state`` | float32 | (29,) | :data:`lerobot_roman.spec.EXTERO_NAMES` |
| ``action`` | float32 | (4,) | :data:`lerobot_roman.spec.ACTION_NAMES` |
| ``next.reward`` | float32 | (1,) | None |
| ``next.done`` | bool | (1,) | None |
| ``next.success`` | bool | (1,) | None |
| ``expert_weights`` (gating datasets) | float32 | (7,) | :data:`lerobot_roman.spec.EXPERT_WEIGHT_NAMES` |
| ``sim_state`` (``--sim-state``) | float32 | (``RomanLabEnv.sim_state_size``,) | None |
| ``executed_action`` (``--dart-sigma``) | float32 | (4,) | :data:`lerobot_roman.spec.ACTION_NAMES` |

A frame holds the observation the demonstrator saw, the action it chose from it, and the reward / end flags of the
step that action caused. ``expert_weights`` is the sequencer's one-hot choice (a label for the gating network, not
an input: its key does not start with ``observation.``). ``sim_state`` is ``RomanLabEnv.get_sim_state()`` of the
state the frame's observation was taken in (stored as float32: LeRobot rejects float64, and float32 is ample to
replay poses frame by frame). The task string of a frame is :data:`lerobot_roman.spec.SKILL_DESCRIPTIONS`
``[skill]`` in a skill dataset and :func:`lerobot_roman.spec.scenario_description` of the episode's chain in a
gating dataset. ``fps`` is 10 (the lab's decision rate), ``robot_type`` ``"roman_panda"``, no videos. The sidecar
``meta/roman.json`` (:data:`lerobot_roman.spec.ROMAN_META_FILE`) records ``kind``, ``skill``, ``scenarios``,
``noise_cm``, ``generator`` (``"oracle"``), the ``command`` that reproduces the dataset and, per episode, its
seed (and scenario), and ``dart_sigma``.

The demonstrator
----------------
Episodes are played by the oracle (:mod:`lerobot_roman.env.oracle`): each action is a function of the current
simulator state, so behavioural cloning can imitate it and the same oracle can label any other state (DAgger). Its
gripper labels ramp with the distance to the grasp pose (+1 far, -1 at the grasp, the dead zone between), so closing
is not a single frame that a regression would average away. ``dart_sigma`` > 0 (DART, Laskey et al. 2017) executes
the oracle's velocity plus Gaussian noise while recording the oracle's label as ``action`` and the executed command
as ``executed_action``: the episodes then visit the states a learner's errors lead to, each labelled with the
oracle's correction there (a replay executes ``executed_action``).

Seeds, order and discarded episodes
-----------------------------------
Only successful episodes are kept. A skill dataset tries seeds ``seed, seed + 1, ...`` and keeps the first
``episodes`` that succeed, in seed order; with no failure, episode ``i`` has seed ``seed + i``. A gating dataset
over ``n`` scenarios is **interleaved**: episodes go ``S1, S2, ..., S7, S1, S2, ...`` (in the order the scenarios
were given), and attempt ``a`` of the ``j``-th scenario uses seed ``seed + a * n + j``, so again episode ``i`` has
seed ``seed + i`` when nothing fails. Interleaving keeps every prefix of the dataset balanced across scenarios
(training on its first episodes, e.g. with ``lerobot-train --dataset.episodes``, still sees every scenario).
Each skill or scenario may use at most ``3 ×`` the episodes it needs; past that (or as soon as that cap can no
longer be met) a :class:`DemoGenerationError` names how many succeeded. A failed episode is never written; the
report and the sidecar count it under ``discarded``, with its seed.

Every episode runs in a fresh environment seeded as above, so a dataset depends only on its arguments: the same
seed gives the same dataset whatever ``workers`` is.

Speed
-----
Episodes run in ``workers`` worker processes (fresh single-threaded ``python`` processes that import only numpy,
gymnasium and mujoco, so no ``if __name__ == "__main__"`` guard is needed around a call), each returning the
frames of a finished episode as numpy arrays; the main process writes them with
``LeRobotDataset.create`` / ``add_frame`` / ``save_episode`` / ``finalize`` while the workers go on. ``workers=1``
runs everything in the calling process. LeRobot's per-episode image-embedding pass (about 3 ms per frame, a no-op
for these state-only datasets) is skipped while writing. The seven 20-episode skill sets plus the 42-episode gating
set (182 episodes, 45.7k frames) cost about 240 CPU-seconds of episodes in the workers and 26 in the writer
(LeRobot's import included), i.e. a little over two minutes on an otherwise idle 2-core machine
(``benchmarks/demo_generation.py``); physics (``mj_step``) is three quarters of an episode's time.

Nothing half-written is left behind: a dataset is built in a hidden temporary folder next to ``root`` and renamed
to ``root`` only once it is complete (with several skills, the whole set is renamed at once); on any error the
temporary folder is removed. An existing ``root`` is refused before any work and never touched.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import json
import math
import os
import pickle
import queue
import shlex
import shutil
import subprocess
import sys
import threading
import time
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lerobot_roman import spec
from lerobot_roman.datasets.writing import dataset_features  # re-exported: the one definition of our layout

FPS = 10  # the lab's decision rate (control_hz)
ROBOT_TYPE = "roman_panda"
GENERATOR = "oracle"
REWARD_KEY, DONE_KEY, SUCCESS_KEY = spec.NEXT_REWARD_KEY, spec.NEXT_DONE_KEY, spec.NEXT_SUCCESS_KEY
MAX_ATTEMPTS_FACTOR = 3  # a skill or scenario may use at most 3x the episodes it needs
GATING_ORDER = "interleaved"
GATING_DIR = "gating"  # the gating dataset's folder in a demo set
_WORKER_ENV = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}


class DemoGenerationError(RuntimeError):
    """The scripted demonstrator failed too often to collect the requested number of successful episodes."""


def default_workers() -> int:
    """Worker processes used when none is given: the usable cores, at most 8 (the writer is the limit beyond)."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        cores = os.cpu_count() or 1
    return max(1, min(8, cores))


def default_repo_id(skill: str | None = None) -> str:
    """``lerobot_roman/scripted_<skill>`` for a skill dataset, ``lerobot_roman/scripted_gating`` for the MN's."""
    return f"lerobot_roman/scripted_{skill or 'gating'}"


# --------------------------------------------------------------------------------------------------------------
# Input parsing and validation (everything here runs before any episode).
# --------------------------------------------------------------------------------------------------------------
def parse_skills(text: str | Sequence[str]) -> list[str]:
    """``"all"``, one skill name, a comma-separated list, or a list of names → skill names (validated, in order)."""
    items = _split(text)
    if items == ["all"]:
        return list(spec.SKILLS)
    for s in items:
        if s not in spec.SKILL_OBS:
            raise ValueError(f"unknown skill {s!r}; valid skills: {', '.join(spec.SKILLS)} (or 'all')")
    return _no_duplicates(items, "skill")


def parse_scenarios(text: str | Sequence[str]) -> list[str]:
    """``"all"``, ``"S1..S7"`` (a range), ``"S1,S3"`` (a list, ranges allowed inside) or a list → scenario names."""
    items = _split(text)
    if items == ["all"]:
        return list(spec.SCENARIOS)
    valid = (
        f"valid scenarios: {', '.join(spec.SCENARIOS)}, a range such as S1..S7, a list such as S1,S3, or 'all'"
    )
    out: list[str] = []
    for item in items:
        if ".." in item:
            lo, _, hi = item.partition("..")
            lo, hi = lo.strip(), hi.strip()
            names = list(spec.SCENARIOS)
            if lo not in spec.SCENARIOS or hi not in spec.SCENARIOS or names.index(lo) > names.index(hi):
                raise ValueError(f"bad scenario range {item!r}; {valid}")
            out += names[names.index(lo) : names.index(hi) + 1]
        elif item in spec.SCENARIOS:
            out.append(item)
        else:
            raise ValueError(f"unknown scenario {item!r}; {valid}")
    return _no_duplicates(out, "scenario")


def _split(text: str | Sequence[str]) -> list[str]:
    parts = text.split(",") if isinstance(text, str) else list(text)
    items = [str(p).strip() for p in parts if str(p).strip()]
    if not items:
        raise ValueError(f"expected at least one name, got {text!r}")
    return items


def _no_duplicates(items: list[str], what: str) -> list[str]:
    dup = sorted({i for i in items if items.count(i) > 1})
    if dup:
        raise ValueError(f"{what} listed more than once: {', '.join(dup)}")
    return items


def _check_count(n, name: str) -> int:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n <= 0:
        raise ValueError(f"{name} must be a positive integer, got {n!r}")
    return int(n)


def _check_dart(dart_sigma) -> float:
    if not isinstance(dart_sigma, (int, float)) or not math.isfinite(dart_sigma) or not 0 <= dart_sigma <= 1:
        raise ValueError(f"dart_sigma must be in [0, 1] (action units; 0 = off), got {dart_sigma!r}")
    return float(dart_sigma)


def _check_common(root, noise_cm, seed, workers) -> tuple[Path, float, int, int]:
    root = Path(root)
    if root.exists() or root.is_symlink():
        raise FileExistsError(f"{root} already exists; pick a new folder (it is left untouched)")
    bad_noise = isinstance(noise_cm, bool) or not isinstance(noise_cm, (int, float))
    if bad_noise or not math.isfinite(noise_cm) or noise_cm < 0:
        raise ValueError(f"noise_cm must be a finite number >= 0 (the paper sweeps 0-2.5 cm), got {noise_cm!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    workers = default_workers() if workers is None else workers
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    return root, float(noise_cm), int(seed), int(workers)


# --------------------------------------------------------------------------------------------------------------
# Dataset features.
# --------------------------------------------------------------------------------------------------------------
# --------------------------------------------------------------------------------------------------------------
# One episode (runs in a worker process, or in the caller's with workers=1).
# --------------------------------------------------------------------------------------------------------------
class _PreStepSimState:
    """Env proxy that stores ``get_sim_state()`` just before every step: the state the step's observation came from."""

    def __init__(self, env):
        self.env = env
        self.unwrapped = env.unwrapped
        self.states: list[np.ndarray] = []

    def reset(self, **kwargs):
        self.states.clear()
        return self.env.reset(**kwargs)

    def step(self, action):
        self.states.append(self.unwrapped.get_sim_state().astype(np.float32))
        return self.env.step(action)

    def __getattr__(self, name):
        return getattr(self.env, name)


def run_episode(task: str, seed: int, noise_cm: float = 0.0, gating: bool = False, sim_state: bool = False,
                dart_sigma: float = 0.0) -> dict:
    """Play one oracle episode of ``task`` (a skill or scenario) in a fresh env seeded with ``seed``.

    ``dart_sigma`` > 0 perturbs the executed velocity (DART); ``action`` is then the oracle's label and
    ``executed_action`` what the env was given.

    Returns ``{"task", "seed", "success", "steps", "physics_unstable"}`` and, for a successful episode, ``"frames"``:
    ``{feature: array (steps, ...)}`` with exactly the keys of :func:`dataset_features` ``(gating, sim_state, dart)``.
    """
    from lerobot_roman.env import make_env, oracle

    env = make_env(task, noise_cm=noise_cm, disable_env_checker=True)
    rec = _PreStepSimState(env) if sim_state else env
    buf: dict[str, list] = {k: [] for k in ("state", "env", "action", "executed", "weights", "reward", "done",
                                            "success")}

    def on_step(obs, action, executed, weights, reward, terminated, truncated, info):
        buf["state"].append(obs["agent_pos"])
        buf["env"].append(obs["environment_state"])
        buf["action"].append(action)
        buf["executed"].append(executed)
        buf["weights"].append(weights)
        buf["reward"].append(reward)
        buf["done"].append(terminated or truncated)
        buf["success"].append(info["is_success"])

    try:
        out = oracle.play_episode(rec, seed, on_step=on_step, dart_sigma=dart_sigma)
    finally:
        env.close()
    result = {
        "task": task,
        "seed": int(seed),
        "success": bool(out["success"]),
        "steps": int(out["steps"]),
        "physics_unstable": bool(out.get("physics_unstable", False)),
    }
    if result["success"]:
        frames = {
            spec.OBS_STATE_KEY: np.asarray(buf["state"], dtype=np.float32),
            spec.OBS_ENV_STATE_KEY: np.asarray(buf["env"], dtype=np.float32),
            spec.ACTION_KEY: np.asarray(buf["action"], dtype=np.float32),
            REWARD_KEY: np.asarray(buf["reward"], dtype=np.float32).reshape(-1, 1),
            DONE_KEY: np.asarray(buf["done"], dtype=bool).reshape(-1, 1),
            SUCCESS_KEY: np.asarray(buf["success"], dtype=bool).reshape(-1, 1),
        }
        if dart_sigma > 0:
            frames[spec.EXECUTED_ACTION_KEY] = np.asarray(buf["executed"], dtype=np.float32)
        if gating:
            frames[spec.EXPERT_WEIGHTS_KEY] = np.asarray(buf["weights"], dtype=np.float32)
        if sim_state:
            frames[spec.SIM_STATE_KEY] = np.stack(rec.states)
        result["frames"] = frames
    return result


class _InlineExecutor:
    """``workers=1``: run each episode immediately in this process (same code path, no pool)."""

    def submit(self, fn, *args) -> cf.Future:
        fut: cf.Future = cf.Future()
        try:
            fut.set_result(fn(*args))
        except Exception as e:  # handed to the caller through the future, as a pool would
            fut.set_exception(e)
        return fut

    def shutdown(self, kill: bool = False) -> None:
        pass


class WorkerError(RuntimeError):
    """An episode raised in a worker process (the message holds the worker's traceback), or a worker died."""


class _WorkerPool:
    """``n`` fresh ``python`` processes running :func:`_worker_loop`, fed one job at a time; ``submit`` → Future.

    Not ``multiprocessing``: its spawn and forkserver workers re-run the caller's ``__main__`` (a script's top-level
    imports, or the whole script without an ``if __name__ == "__main__"`` guard) and fail from stdin; fork copies a
    process that already runs torch's threads. These workers import only numpy, gymnasium and mujoco, run
    single-threaded, ignore Ctrl-C (the caller stops them) and talk pickle over their stdin / a private copy of
    their stdout (anything the episode code prints goes to stderr).
    """

    def __init__(self, n: int):
        import lerobot_roman

        pkg_parent = str(Path(lerobot_roman.__file__).resolve().parent.parent)
        code = (
            f"import sys; sys.path.insert(0, {pkg_parent!r}); "
            "from lerobot_roman.datasets.generate import _worker_loop; _worker_loop()"
        )
        env = {**os.environ, **_WORKER_ENV}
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
                fut.set_exception(WorkerError(f"a demo worker process died (exit code {code}): {e!r}"))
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
        """Cancel the queued jobs; then stop the workers after their current episode, or at once with ``kill``."""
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


def _worker_loop() -> None:
    """Body of a :class:`_WorkerPool` process: read ``(module, function, args)``, reply ``(ok, result | traceback)``."""
    import importlib
    import signal
    import traceback

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    import lerobot_roman.env.lab_env  # noqa: F401 - import gymnasium and mujoco before the first job arrives

    out = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)  # stray prints from the episode code must not corrupt the reply stream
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


def _make_executor(workers: int, n_tasks: int):
    n = max(1, min(workers, n_tasks))
    if n == 1:
        return _InlineExecutor(), 1
    return _WorkerPool(n), n


# --------------------------------------------------------------------------------------------------------------
# Scheduling: streams of seeded attempts, kept in seed order.
# --------------------------------------------------------------------------------------------------------------
@dataclass
class _Stream:
    """The attempts for one skill or scenario of a dataset: attempt ``a`` has seed ``seed0 + a * stride``."""

    task: str
    seed0: int
    stride: int
    need: int
    cap: int
    results: dict[int, dict] = field(default_factory=dict)  # completed attempts not yet consumed
    next_attempt: int = 0
    in_flight: int = 0
    prefix: int = 0  # attempts [0, prefix) are consumed, in order
    kept: list[dict] = field(default_factory=list)
    discarded: list[dict] = field(default_factory=list)
    failed: int = 0  # failures among all completed attempts
    succeeded: int = 0  # successes among all completed attempts

    def seed(self, attempt: int) -> int:
        return self.seed0 + attempt * self.stride

    def wants_more(self) -> bool:
        return self.succeeded + self.in_flight < self.need and self.next_attempt < self.cap

    def record(self, attempt: int, result: dict) -> None:
        self.in_flight -= 1
        self.results[attempt] = result
        if result["success"]:
            self.succeeded += 1
        else:
            self.failed += 1
        while self.prefix in self.results and len(self.kept) < self.need:
            r = self.results.pop(self.prefix)
            self.prefix += 1
            (self.kept if r["success"] else self.discarded).append(r)

    @property
    def complete(self) -> bool:
        return len(self.kept) >= self.need

    @property
    def impossible(self) -> bool:
        return self.cap - self.failed < self.need


@dataclass
class _Job:
    """One dataset to write."""

    kind: str  # "skill" | "gating"
    skill: str | None
    scenarios: list[str]
    root: Path  # where the finished dataset ends up
    build_root: Path  # where it is written
    repo_id: str
    streams: list[_Stream]
    order: list[tuple[int, int]]  # dataset episode -> (stream, k-th kept episode of that stream)
    noise_cm: float
    seed: int
    sim_state: bool
    command: str
    dart_sigma: float = 0.0
    written: int = 0
    frames: int = 0
    dataset: object = None
    t_start: float | None = None
    t_end: float | None = None
    sim_state_size: int | None = None
    episode_seeds: list[int] = field(default_factory=list)
    episode_tasks: list[str] = field(default_factory=list)

    @property
    def gating(self) -> bool:
        return self.kind == "gating"

    @property
    def done(self) -> bool:
        return self.written == len(self.order)

    def task_string(self, stream: _Stream) -> str:
        if self.kind == "skill":
            return spec.SKILL_DESCRIPTIONS[stream.task]
        return spec.scenario_description(spec.SCENARIOS[stream.task])


def _skill_job(skill, episodes, root, build_root, repo_id, noise_cm, seed, sim_state, command,
               dart_sigma=0.0) -> _Job:
    stream = _Stream(skill, seed, 1, episodes, MAX_ATTEMPTS_FACTOR * episodes)
    return _Job("skill", skill, [], root, build_root, repo_id, [stream], [(0, k) for k in range(episodes)],
                noise_cm, seed, sim_state, command, dart_sigma)  # fmt: skip


def _gating_job(scenarios, per_scenario, root, build_root, repo_id, noise_cm, seed, sim_state, command,
                dart_sigma=0.0) -> _Job:
    n = len(scenarios)
    cap = MAX_ATTEMPTS_FACTOR * per_scenario
    streams = [_Stream(s, seed + j, n, per_scenario, cap) for j, s in enumerate(scenarios)]
    order = [(j, k) for k in range(per_scenario) for j in range(n)]  # interleaved: S1, S2, ..., S1, S2, ...
    return _Job("gating", None, list(scenarios), root, build_root, repo_id, streams, order, noise_cm, seed,
                sim_state, command, dart_sigma)  # fmt: skip


def _next_stream(jobs: list[_Job]) -> tuple[_Job, _Stream] | None:
    """The stream whose next attempt fills the earliest unwritten episode (first dataset first)."""
    best, best_key = None, None
    for ji, job in enumerate(jobs):
        n = len(job.streams)
        for si, st in enumerate(job.streams):
            if st.wants_more():
                key = (ji, (st.succeeded + st.in_flight) * n + si)
                if best_key is None or key < best_key:
                    best, best_key = (job, st), key
    return best


def _failure_message(job: _Job, st: _Stream) -> str:
    what = f"skill {st.task}" if job.kind == "skill" else f"scenario {st.task} ({' -> '.join(spec.SCENARIOS[st.task])})"
    failed_seeds = sorted(
        r["seed"] for r in [*st.discarded, *st.results.values()] if not r["success"]
    )
    return (
        f"the oracle demonstrator failed too often on {what} at noise {job.noise_cm} cm (DART sigma {job.dart_sigma:g}): {st.succeeded} of "
        f"{st.succeeded + st.failed} episodes succeeded, but {st.need} are needed and at most {st.cap} may be tried "
        f"(failed seeds: {', '.join(map(str, failed_seeds[:20]))}{' ...' if len(failed_seeds) > 20 else ''}). "
        f"Ask for fewer episodes, lower --noise-cm, or try another --seed; "
        f"`lerobot-roman check --task {st.task} --noise-cm {job.noise_cm}` shows the success rate. "
        f"Nothing was written."
    )


# --------------------------------------------------------------------------------------------------------------
# Writing.
# --------------------------------------------------------------------------------------------------------------
def _open_dataset(job: _Job, sim_state_size: int | None):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    job.sim_state_size = sim_state_size
    job.build_root.parent.mkdir(parents=True, exist_ok=True)
    job.dataset = LeRobotDataset.create(
        job.repo_id,
        fps=FPS,
        root=job.build_root,
        features=dataset_features(job.gating, sim_state_size, dart=job.dart_sigma > 0),
        robot_type=ROBOT_TYPE,
        use_videos=False,
    )


def _write_episode(job: _Job, stream: _Stream, result: dict) -> None:
    frames = result.pop("frames")
    if job.dataset is None:
        sim = frames[spec.SIM_STATE_KEY].shape[1] if spec.SIM_STATE_KEY in frames else None
        _open_dataset(job, sim)
    ds = job.dataset
    task = job.task_string(stream)
    keys = list(frames)
    n = frames[spec.ACTION_KEY].shape[0]
    for t in range(n):
        frame = {k: frames[k][t] for k in keys}
        frame["task"] = task
        ds.add_frame(frame)
    ds.save_episode()
    job.frames += n
    job.episode_seeds.append(result["seed"])
    job.episode_tasks.append(stream.task)


def _finish(job: _Job) -> None:
    job.dataset.finalize()
    meta = _sidecar(job)
    path = job.build_root / spec.ROMAN_META_FILE
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(meta, indent=2) + "\n")
    job.t_end = time.perf_counter()


def _discarded(job: _Job) -> list[dict]:
    return [r for st in job.streams for r in st.discarded]


def _sidecar(job: _Job) -> dict:
    from lerobot_roman import __version__

    disc = _discarded(job)
    meta = {
        "kind": job.kind,
        "skill": job.skill,
        "scenarios": list(job.scenarios),
        "noise_cm": job.noise_cm,
        "generator": GENERATOR,
        "dart_sigma": job.dart_sigma,
        "command": job.command,
        "seed": job.seed,
        "episodes": job.written,
        "frames": job.frames,
        "episode_seeds": list(job.episode_seeds),
        "discarded": len(disc),
        "discarded_seeds": sorted(r["seed"] for r in disc),
        "sim_state": job.sim_state,
        "sim_state_size": job.sim_state_size,
        "fps": FPS,
        "lerobot_roman_version": __version__,
    }
    if job.gating:
        meta["episode_scenarios"] = list(job.episode_tasks)
        meta["episode_order"] = GATING_ORDER
        meta["per_scenario"] = job.streams[0].need
    return meta


def _report(job: _Job) -> dict:
    disc = _discarded(job)
    seconds = (job.t_end or time.perf_counter()) - (job.t_start or time.perf_counter())
    rep = {
        "root": str(job.root),
        "repo_id": job.repo_id,
        "kind": job.kind,
        "skill": job.skill,
        "scenarios": list(job.scenarios),
        "noise_cm": job.noise_cm,
        "seed": job.seed,
        "episodes": job.written,
        "frames": job.frames,
        "discarded": len(disc),
        "discarded_seeds": sorted(r["seed"] for r in disc),
        "episode_seeds": list(job.episode_seeds),
        "sim_state": job.sim_state,
        "seconds": round(seconds, 3),
        "frames_per_s": round(job.frames / seconds, 1) if seconds > 0 else None,
        "command": job.command,
    }
    if job.gating:
        rep["episode_scenarios"] = list(job.episode_tasks)
    return rep


def _run_jobs(jobs: list[_Job], workers: int, progress: bool) -> None:
    """Play and write every job's episodes; raises (leaving the build roots to the caller to remove) on failure."""
    total = sum(len(j.order) for j in jobs)
    executor, n_workers = _make_executor(workers, total)  # the workers import mujoco while we import LeRobot
    window = 1 if n_workers == 1 else 2 * n_workers
    pending: dict[cf.Future, tuple[_Job, _Stream, int]] = {}
    bar, threads = None, None
    try:
        import torch

        from lerobot_roman.datasets.writing import skip_identity_image_embedding

        threads = torch.get_num_threads()
        torch.set_num_threads(1)
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=total, unit="ep", desc="demos", dynamic_ncols=True)
        with skip_identity_image_embedding():
            while not all(j.done for j in jobs):
                while len(pending) < window and (nxt := _next_stream(jobs)) is not None:
                    job, st = nxt
                    if job.t_start is None:
                        job.t_start = time.perf_counter()
                    a = st.next_attempt
                    st.next_attempt += 1
                    st.in_flight += 1
                    fut = executor.submit(run_episode, st.task, st.seed(a), job.noise_cm, job.gating, job.sim_state,
                                          job.dart_sigma)
                    pending[fut] = (job, st, a)
                if not pending:  # nothing left to try and not done: cannot happen unless a cap was hit
                    job, st = next((j, s) for j in jobs for s in j.streams if not s.complete)
                    raise DemoGenerationError(_failure_message(job, st))
                finished, _ = cf.wait(pending, return_when=cf.FIRST_COMPLETED)
                for fut in finished:
                    job, st, a = pending.pop(fut)
                    try:
                        result = fut.result()
                    except Exception as e:
                        e.add_note(f"(while playing the oracle {st.task} episode with seed {st.seed(a)})")
                        raise
                    st.record(a, result)
                    if st.impossible:
                        raise DemoGenerationError(_failure_message(job, st))
                for job in jobs:
                    while not job.done:
                        si, k = job.order[job.written]
                        st = job.streams[si]
                        if k >= len(st.kept):
                            break
                        _write_episode(job, st, st.kept[k])
                        job.written += 1
                        if bar is not None:
                            bar.update(1)
                            bar.set_postfix_str(
                                f"{Path(job.root).name}: {job.written}/{len(job.order)}, "
                                f"discarded {sum(len(_discarded(j)) for j in jobs)}"
                            )
                    if job.done and job.t_end is None:
                        _finish(job)
    except BaseException:
        executor.shutdown(kill=True)
        raise
    else:
        executor.shutdown()
    finally:
        if bar is not None:
            bar.close()
        if threads is not None:
            sys.modules["torch"].set_num_threads(threads)
        for job in jobs:
            if job.dataset is not None and job.t_end is None:
                try:
                    job.dataset.finalize()  # close the parquet writers before the folder is removed
                except Exception:  # noqa: BLE001 - the original error matters, not this one
                    pass


def _build_and_publish(make_jobs: Callable[[Path], list[_Job]], root: Path, multi: bool, workers: int,
                       progress: bool) -> list[_Job]:
    """Write the jobs into a hidden folder next to ``root``, then rename it to ``root``; remove it on failure."""
    tmp = root.parent / f".{root.name}.partial-{uuid.uuid4().hex[:8]}"
    jobs = make_jobs(tmp)
    try:
        if multi:
            tmp.mkdir(parents=True)
        _run_jobs(jobs, workers, progress)
        if root.exists() or root.is_symlink():
            raise FileExistsError(f"{root} appeared while the demonstrations were generated; they were not written")
        os.rename(tmp, root)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return jobs


# --------------------------------------------------------------------------------------------------------------
# Public API.
# --------------------------------------------------------------------------------------------------------------
def _cli_command(argv: list[str]) -> str:
    return shlex.join(["lerobot-roman", "demos", *argv])


def _common_argv(noise_cm, root, repo_id, seed, sim_state, dart_sigma=0.0) -> list[str]:
    argv = ["--noise-cm", f"{noise_cm:g}", "--root", str(root), "--seed", str(seed)]
    if dart_sigma > 0:
        argv += ["--dart-sigma", f"{dart_sigma:g}"]
    if repo_id is not None:
        argv += ["--repo-id", repo_id]
    if sim_state:
        argv.append("--sim-state")
    return argv


def generate_skill_dataset(
    skill: str,
    episodes: int,
    root: str | Path,
    noise_cm: float = 0.0,
    repo_id: str | None = None,
    seed: int = 0,
    sim_state: bool = False,
    progress: bool = True,
    command: str | None = None,
    *,
    workers: int | None = None,
    dart_sigma: float = 0.0,
) -> dict:
    """Write ``episodes`` successful scripted demonstrations of ``skill`` as a LeRobotDataset at ``root``.

    Args:
        skill: one of :data:`lerobot_roman.spec.SKILLS`.
        episodes: successful episodes to keep (failed ones are discarded and replaced, up to 3x ``episodes``
            attempts).
        root: the dataset folder to create; it must not exist.
        noise_cm: σ of the Gaussian observation noise on the object positions, in cm.
        repo_id: the dataset's repo id (default ``lerobot_roman/scripted_<skill>``).
        seed: the first episode seed (episode ``i`` uses ``seed + i`` when nothing fails).
        sim_state: also store ``sim_state`` per frame (for exact replays in the viewer).
        progress: show a tqdm progress bar.
        command: the command line stored in the sidecar (default: the equivalent ``lerobot-roman demos`` call).
        workers: worker processes (default :func:`default_workers`; 1 runs in this process). The dataset does
            not depend on it.

    Returns:
        A report: ``root``, ``repo_id``, ``kind``, ``skill``, ``scenarios``, ``noise_cm``, ``seed``, ``episodes``,
        ``frames``, ``discarded`` (failed episodes), ``discarded_seeds``, ``episode_seeds``, ``sim_state``,
        ``seconds``, ``frames_per_s``, ``command``.

    Raises:
        ValueError: unknown skill, ``episodes`` <= 0, bad ``noise_cm`` / ``seed`` / ``workers`` (before any work).
        FileExistsError: ``root`` exists (it is left untouched).
        DemoGenerationError: too many episodes failed; nothing is written.
    """
    (skill,) = _single(parse_skills(skill), "skill")
    episodes = _check_count(episodes, "episodes")
    root, noise_cm, seed, workers = _check_common(root, noise_cm, seed, workers)
    dart_sigma = _check_dart(dart_sigma)
    repo_id = repo_id or default_repo_id(skill)
    if command is None:
        command = _cli_command(["--skill", skill, "--episodes", str(episodes),
                                *_common_argv(noise_cm, root, repo_id, seed, sim_state, dart_sigma)])  # fmt: skip
    jobs = _build_and_publish(
        lambda tmp: [_skill_job(skill, episodes, root, tmp, repo_id, noise_cm, seed, sim_state, command,
                                dart_sigma)],
        root, False, workers, progress,
    )  # fmt: skip
    return _report(jobs[0])


def generate_skill_datasets(
    skills: str | Sequence[str],
    episodes: int,
    root: str | Path,
    noise_cm: float = 0.0,
    repo_id: str | None = None,
    seed: int = 0,
    sim_state: bool = False,
    progress: bool = True,
    command: str | None = None,
    *,
    workers: int | None = None,
    dart_sigma: float = 0.0,
) -> dict:
    """One skill dataset per skill in ``skills`` (``"all"``, a comma list or a list), at ``root/<skill>/``.

    :func:`generate_demo_set` without a gating dataset; see there for ``repo_id``, the layout and the report.
    """
    return generate_demo_set(root, skills=skills, episodes=episodes, noise_cm=noise_cm, repo_id=repo_id, seed=seed,
                             sim_state=sim_state, progress=progress, command=command, workers=workers,
                             dart_sigma=dart_sigma)  # fmt: skip


def generate_demo_set(
    root: str | Path,
    skills: str | Sequence[str] | None = "all",
    episodes: int | None = 20,
    scenarios: str | Sequence[str] | None = "all",
    per_scenario: int | None = 6,
    noise_cm: float = 0.0,
    repo_id: str | None = None,
    seed: int = 0,
    sim_state: bool = False,
    progress: bool = True,
    command: str | None = None,
    *,
    workers: int | None = None,
    dart_sigma: float = 0.0,
) -> dict:
    """Everything BC needs in one folder: ``root/<skill>/`` per skill and ``root/gating/`` (the defaults: the
    paper's 20 demonstrations per expert and 6 per scenario S1..S7 for the gating network).

    ``skills=None`` (or ``episodes=None``) leaves out the skill datasets, ``scenarios=None`` (or
    ``per_scenario=None``) the gating one. All datasets share one worker pool, and ``root`` appears only once every
    one of them is complete. ``repo_id``, if given, is a prefix: ``<repo_id>_<skill>`` and ``<repo_id>_gating``
    (default ``lerobot_roman/scripted_<skill>`` / ``lerobot_roman/scripted_gating``). Every skill uses the seeds
    ``seed, seed + 1, ...``; the gating dataset those of :func:`generate_gating_dataset`. The other arguments are
    those of :func:`generate_skill_dataset`.

    Returns ``{"root", "datasets": [one report per dataset, skills first], "episodes", "frames", "discarded",
    "seconds", "frames_per_s"}``.
    """
    skill_list = parse_skills(skills) if skills is not None and episodes is not None else []
    scen_list = parse_scenarios(scenarios) if scenarios is not None and per_scenario is not None else []
    if not skill_list and not scen_list:
        raise ValueError("nothing to generate: give skills and episodes, or scenarios and per_scenario, or both")
    if skill_list:
        episodes = _check_count(episodes, "episodes")
    if scen_list:
        per_scenario = _check_count(per_scenario, "per_scenario")
    root, noise_cm, seed, workers = _check_common(root, noise_cm, seed, workers)
    dart_sigma = _check_dart(dart_sigma)
    if command is None:
        argv = []
        if skill_list:
            argv += ["--skill", "all" if skill_list == list(spec.SKILLS) else ",".join(skill_list),
                     "--episodes", str(episodes)]  # fmt: skip
        if scen_list:
            argv += ["--scenarios", ",".join(scen_list), "--per-scenario", str(per_scenario)]
        command = _cli_command([*argv, *_common_argv(noise_cm, root, repo_id, seed, sim_state, dart_sigma)])

    def make(tmp: Path) -> list[_Job]:
        jobs = [
            _skill_job(s, episodes, root / s, tmp / s, f"{repo_id}_{s}" if repo_id else default_repo_id(s),
                       noise_cm, seed, sim_state, command, dart_sigma)
            for s in skill_list
        ]  # fmt: skip
        if scen_list:
            rid = f"{repo_id}_{GATING_DIR}" if repo_id else default_repo_id(None)
            jobs.append(_gating_job(scen_list, per_scenario, root / GATING_DIR, tmp / GATING_DIR, rid, noise_cm, seed,
                                    sim_state, command, dart_sigma))  # fmt: skip
        return jobs

    t0 = time.perf_counter()
    jobs = _build_and_publish(make, root, True, workers, progress)
    return _summary(root, [_report(j) for j in jobs], time.perf_counter() - t0)


def generate_gating_dataset(
    scenarios: str | Sequence[str],
    per_scenario: int,
    root: str | Path,
    noise_cm: float = 0.0,
    repo_id: str | None = None,
    seed: int = 0,
    sim_state: bool = False,
    progress: bool = True,
    command: str | None = None,
    *,
    workers: int | None = None,
    dart_sigma: float = 0.0,
) -> dict:
    """Write the gating network's (MN's) demonstrations: ``per_scenario`` successful episodes of each scenario.

    ``scenarios`` is a list of names (``["S1", "S2"]``) or a string (``"S1..S7"``, ``"S1,S3"``, ``"all"``).
    Episodes are interleaved (S1, S2, ..., S1, S2, ...; see the module docstring for the seeds); each episode's
    task is :func:`lerobot_roman.spec.scenario_description` of its chain and every frame carries
    ``expert_weights``, the sequencer's one-hot choice of expert. ``repo_id`` defaults to
    ``lerobot_roman/scripted_gating``. The other arguments, the report and the errors are those of
    :func:`generate_skill_dataset` (the report adds ``episode_scenarios``).
    """
    scenarios = parse_scenarios(scenarios)
    per_scenario = _check_count(per_scenario, "per_scenario")
    root, noise_cm, seed, workers = _check_common(root, noise_cm, seed, workers)
    dart_sigma = _check_dart(dart_sigma)
    repo_id = repo_id or default_repo_id(None)
    if command is None:
        command = _cli_command(["--scenarios", ",".join(scenarios), "--per-scenario", str(per_scenario),
                                *_common_argv(noise_cm, root, repo_id, seed, sim_state, dart_sigma)])  # fmt: skip
    jobs = _build_and_publish(
        lambda tmp: [_gating_job(scenarios, per_scenario, root, tmp, repo_id, noise_cm, seed, sim_state, command,
                                 dart_sigma)],
        root, False, workers, progress,
    )  # fmt: skip
    return _report(jobs[0])


def _single(items: list[str], what: str) -> list[str]:
    if len(items) != 1:
        raise ValueError(f"expected one {what}, got {', '.join(items)}; use generate_skill_datasets for several")
    return items


def _summary(root: Path, reports: list[dict], seconds: float) -> dict:
    frames = sum(r["frames"] for r in reports)
    return {
        "root": str(root),
        "datasets": reports,
        "episodes": sum(r["episodes"] for r in reports),
        "frames": frames,
        "discarded": sum(r["discarded"] for r in reports),
        "seconds": round(seconds, 3),
        "frames_per_s": round(frames / seconds, 1) if seconds > 0 else None,
    }


# --------------------------------------------------------------------------------------------------------------
# CLI: lerobot-roman demos
# --------------------------------------------------------------------------------------------------------------
def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = (
        "layout of --root:\n"
        "  --skill NAME                  ROOT is the dataset\n"
        "  --skill all (or a list)       ROOT/<skill>/ per skill\n"
        "  --scenarios SPEC              ROOT is the gating dataset\n"
        "  --skill ... --scenarios ...   ROOT/<skill>/ per skill and ROOT/gating/\n\n"
        "examples:\n"
        "  lerobot-roman demos --skill all --episodes 20 --root demos/skills\n"
        "  lerobot-roman demos --scenarios S1..S7 --per-scenario 6 --root demos/gating\n"
        "  lerobot-roman demos --skill all --episodes 20 --scenarios all --per-scenario 6 --root demos"
    )
    what = parser.add_argument_group("what to generate (--skill, --scenarios, or both)")
    what.add_argument("--skill", metavar="NAME|all",
                      help=f"skill dataset(s): {', '.join(spec.SKILLS)}, a comma list, or 'all'")
    what.add_argument("--episodes", type=int, metavar="N", help="successful episodes per skill (with --skill)")
    what.add_argument("--scenarios", metavar="SPEC",
                      help="the gating (MN) dataset over these scenarios: 'S1..S7', 'S1,S3' or 'all'")
    what.add_argument("--per-scenario", type=int, metavar="K",
                      help="successful episodes per scenario (with --scenarios)")
    parser.add_argument("--root", required=True, type=Path, metavar="DIR", help="folder to create (must not exist)")
    parser.add_argument("--noise-cm", type=float, default=0.0, metavar="LEVEL",
                        help="observation noise level on object positions, cm, under the paper's model (sigma = "
                             "level/3, clipped at +-level; the paper: 0-2.5; default 0)")
    parser.add_argument("--dart-sigma", type=float, default=0.0, metavar="SIGMA",
                        help="DART: execute the oracle's velocity + N(0, SIGMA) (action units) while recording the "
                             "oracle's label as `action` and the executed one as `executed_action` (default 0: off)")
    parser.add_argument("--repo-id", default=None,
                        help="dataset repo id (default lerobot_roman/scripted_<skill> or "
                             "lerobot_roman/scripted_gating); for several datasets a prefix: <repo-id>_<skill>, "
                             "<repo-id>_gating")
    parser.add_argument("--push", action="store_true", help="push the dataset(s) to the Hub (needs --repo-id)")
    parser.add_argument("--seed", type=int, default=0, help="first episode seed (default 0)")
    parser.add_argument("--sim-state", action="store_true",
                        help="also store the simulator state per frame (exact replays in `lerobot-roman viz`)")
    parser.add_argument("--workers", type=int, default=None,
                        help=f"worker processes (default {default_workers()} here; 1 = in this process); "
                             "the datasets do not depend on it")
    parser.add_argument("--quiet", action="store_true", help="no progress bar (the summary is still printed)")


def _validate_args(args: argparse.Namespace) -> None:
    if args.skill is None and args.scenarios is None:
        raise ValueError("give --skill NAME|all --episodes N (skill datasets), --scenarios SPEC --per-scenario K "
                         "(the gating dataset), or both")  # fmt: skip
    if args.skill is not None:
        parse_skills(args.skill)
        if args.episodes is None:
            raise ValueError("--skill needs --episodes N (successful episodes per skill)")
        _check_count(args.episodes, "--episodes")
    elif args.episodes is not None:
        raise ValueError("--episodes goes with --skill; for the gating dataset use --per-scenario")
    if args.scenarios is not None:
        parse_scenarios(args.scenarios)
        if args.per_scenario is None:
            raise ValueError("--scenarios needs --per-scenario K (successful episodes per scenario)")
        _check_count(args.per_scenario, "--per-scenario")
    elif args.per_scenario is not None:
        raise ValueError("--per-scenario goes with --scenarios; for skill datasets use --episodes")
    if args.push and not args.repo_id:
        raise ValueError("--push needs --repo-id (the Hub dataset id, e.g. your-name/roman_demos)")
    _check_common(args.root, args.noise_cm, args.seed, args.workers)
    _check_dart(args.dart_sigma)


def _args_command(args: argparse.Namespace) -> str:
    argv = []
    if args.skill is not None:
        argv += ["--skill", args.skill, "--episodes", str(args.episodes)]
    if args.scenarios is not None:
        argv += ["--scenarios", args.scenarios, "--per-scenario", str(args.per_scenario)]
    argv += _common_argv(args.noise_cm, args.root, args.repo_id, args.seed, args.sim_state, args.dart_sigma)
    if args.push:
        argv.append("--push")
    return _cli_command(argv)


def run(args: argparse.Namespace) -> int:
    _validate_args(args)
    command = _args_command(args)
    kw = dict(noise_cm=args.noise_cm, repo_id=args.repo_id, seed=args.seed, sim_state=args.sim_state,
              progress=not args.quiet, command=command, workers=args.workers, dart_sigma=args.dart_sigma)  # fmt: skip
    one_skill = args.skill is not None and args.skill != "all" and len(parse_skills(args.skill)) == 1
    t0 = time.perf_counter()
    try:
        if args.scenarios is None and one_skill:
            reports = [generate_skill_dataset(args.skill.strip(), args.episodes, args.root, **kw)]
        elif args.skill is None:
            reports = [generate_gating_dataset(args.scenarios, args.per_scenario, args.root, **kw)]
        else:
            reports = generate_demo_set(args.root, args.skill, args.episodes, args.scenarios, args.per_scenario,
                                        **kw)["datasets"]  # fmt: skip
    except DemoGenerationError as e:
        print(f"lerobot-roman demos: error: {e}", file=sys.stderr)
        return 1
    wall = time.perf_counter() - t0
    for r in reports:
        what = r["skill"] or "gating " + ",".join(r["scenarios"])
        seeds = f" (seeds {', '.join(map(str, r['discarded_seeds']))})" if r["discarded"] else ""
        print(f"wrote {r['root']} ({r['repo_id']}, {what}): {r['episodes']} episodes, {r['frames']} frames, "
              f"{r['discarded']} discarded{seeds}")  # fmt: skip
    frames = sum(r["frames"] for r in reports)
    print(
        f"total: {len(reports)} dataset(s), {sum(r['episodes'] for r in reports)} episodes, {frames} frames, "
        f"{sum(r['discarded'] for r in reports)} discarded, {wall:.1f} s ({frames / wall:.0f} frames/s)"
    )
    if args.push:
        from lerobot_roman.hub import push_dataset

        for r in reports:
            url = push_dataset(r["root"], r["repo_id"], command=command)
            print(f"pushed {r['root']} -> {url}")
    return 0
