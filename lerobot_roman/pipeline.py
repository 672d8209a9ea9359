"""``lerobot-roman run``: the main job, end to end: demonstrations -> BC -> evaluation table -> Rerun recording.

Everything runs locally (no Hub account, no display) on embedded defaults sized for a 2-core CPU machine::

    lerobot-roman run                  # the full job (about 20 min of an idle 2-core machine)
    lerobot-roman run --quick          # a first look (few demos, BC steps and episodes; a few minutes)
    lerobot-roman run --dry-run        # list the stages, what is already done and the commands

Stages (each skips itself when its output exists and is complete, so a killed run continues where it stopped;
re-run the same command with the same ``--out``):

1. **demos**: oracle demonstrations with DART noise as LeRobotDatasets (:mod:`lerobot_roman.datasets.generate`):
   ``N`` successful episodes per skill in ``OUT/demos/<skill>`` (the paper's N = 20) and ``K`` per scenario S1..S7
   with the operator's expert weights in ``OUT/demos/gating`` (the paper's 6 per scenario, N = 42).
2. **bc**: behavioural cloning in process (:mod:`lerobot_roman.training.bc`, what ``lerobot-roman train-bc`` runs):
   the seven experts, two at a time on the two cores (``OUT/bc/moe/<skill>``), assembled into one checkpoint
   (``OUT/bc/moe/experts``); then the gating network with the experts frozen (``OUT/bc/moe/gating``) while the
   paper's monolithic baseline trains on the other core (``OUT/bc/monolithic``). Each network's checkpoint is the
   one its selection rollouts liked best; its curve is in ``bc_log.json`` beside it.
3. **eval**: ``lerobot-roman eval-table`` (:mod:`lerobot_roman.training.eval_table`) of both checkpoints on the
   seven skills (experts alone) and S1..S7 at the paper's 0.5 cm, written to ``OUT/eval/<policy>.json``; then
   ``OUT/eval_table.md`` / ``OUT/eval_table.json`` in the paper's layout with the paper's numbers, printed at the
   end.
4. **rerun**: one S7 rollout of the ROMAN checkpoint with its expert-weight timelines, saved to
   ``OUT/rerun/S7_rollout.rrd`` by ``lerobot-roman rollout`` (:mod:`lerobot_roman.viz.rollout`). Open it with
   ``rerun OUT/rerun/S7_rollout.rrd``.

The settings a run was started with are kept in ``OUT/run_config.json``; continuing it with different settings is
refused (the message names the differences), so a resumed run never mixes outputs of two configurations.
Incomplete outputs: datasets are written atomically by the generator, checkpoints by the trainer (a network counts
as done once its checkpoint and log exist), evaluation results and the recording under a temporary name.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import dataclasses
import json
import multiprocessing as mp
import os
import shlex
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from lerobot_roman import spec

DEFAULT_OUT = Path("outputs/roman_run")
CONFIG_FILE = "run_config.json"
RRD_NAME = "S7_rollout.rrd"


# --------------------------------------------------------------------------------------------------------------
# Settings
# --------------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class RunConfig:
    """Everything that determines the outputs of a run (saved as ``OUT/run_config.json``).

    The BC budget comes from measured curves (``docs/bc.md``): the in-process trainer (:mod:`lerobot_roman.training.bc`)
    fits an expert's 10,000 steps in about a minute on one core, and the checkpoint is chosen by selection rollouts
    every ``select_every`` steps (``select_episodes`` episodes; the gating network a fifth of that per scenario). The
    demonstrations are the paper's budget (20 per expert, 6 per scenario) played by the oracle with DART noise
    (``dart_sigma``), at the evaluation's noise level. 5 evaluation episodes per cell keep the job within 20 minutes
    of an idle 2-core machine; the README's table uses ``lerobot-roman eval-table --episodes 100`` on the same
    checkpoints.
    """

    demos_per_skill: int = 20  # the paper's N = 20 per expert
    demos_per_scenario: int = 6  # the paper's N = 42 for the MN: 6 per scenario
    demo_noise_cm: float = 0.5  # the demonstrations see the same observation noise as the evaluation
    dart_sigma: float = 0.3  # DART perturbation of the executed velocity (0: plain demonstrations)
    steps_expert: int = 10_000
    steps_gating: int = 10_000
    steps_monolithic: int = 20_000
    batch_size: int = 256
    select_every: int = 1_000
    select_episodes: int = 10
    eval_episodes: int = 5
    eval_noise_cm: float = 0.5  # the paper's main setting (its noise model: sigma = L/3, clipped at +-L)
    monolithic: bool = True
    seed: int = 0  # demonstrations use seeds seed, seed + 1, ...; training uses 1000 + seed
    eval_seed: int = 100_000  # evaluation episode i uses eval_seed + i (never a demonstration or selection seed)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    def bc_config(self, network: str):
        from lerobot_roman.training.bc import BCConfig

        steps = {"gating": self.steps_gating, "monolithic": self.steps_monolithic}.get(network, self.steps_expert)
        # The gating network is selected on S1..S7 (one episode each, a check every other interval: a scenario
        # episode is up to 2,100 decisions), the monolithic one on the seven skills (a fifth of the episodes each).
        every = 2 * self.select_every if network == "gating" else self.select_every
        episodes = {"gating": max(1, self.select_episodes // 10),
                    "monolithic": max(1, self.select_episodes // 5)}.get(network, self.select_episodes)
        return BCConfig(steps=steps, batch_size=self.batch_size, eval_every=every, eval_episodes=episodes,
                        eval_noise_cm=self.eval_noise_cm, seed=1000 + self.seed)


PRESETS: dict[str, RunConfig] = {
    "default": RunConfig(),
    # A first look: every stage runs, on little data and few steps (the policies are barely trained).
    "quick": RunConfig(demos_per_skill=3, demos_per_scenario=1, steps_expert=50, steps_gating=50,
                       steps_monolithic=50, select_every=50, select_episodes=1, eval_episodes=1, monolithic=False),
}


# --------------------------------------------------------------------------------------------------------------
# Stages
# --------------------------------------------------------------------------------------------------------------
@dataclass
class Stage:
    """One step of the job: its name, whether its output is complete, and what running it means."""

    name: str
    done: bool
    what: str  # one line for the plan
    command: str | None = None  # the equivalent shell command, when there is one
    info: dict = field(default_factory=dict)


def _dataset_complete(root: Path, episodes: int) -> bool:
    """A LeRobotDataset folder with ``episodes`` episodes and our sidecar (the generator renames it in when done)."""
    info = root / "meta" / "info.json"
    if not (info.is_file() and (root / spec.ROMAN_META_FILE).is_file()):
        return False
    try:
        return int(json.loads(info.read_text()).get("total_episodes", -1)) == episodes
    except (OSError, ValueError):
        return False


def _checkpoint_complete(run_dir: Path) -> bool:
    from lerobot_roman.training.bc import CHECKPOINT, LOG_FILE

    ckpt = run_dir / CHECKPOINT
    return (ckpt / "model.safetensors").is_file() and (ckpt / "config.json").is_file() and (
        run_dir / LOG_FILE).is_file()


def _json_complete(path: Path) -> bool:
    try:
        json.loads(path.read_text())
        return True
    except (OSError, ValueError):
        return False


def _train_one(datasets: list[str], network: str, run_dir: str, cfg, init_from: str | None, variant: str) -> dict:
    """A worker's job: fit one network (see :func:`lerobot_roman.training.bc.train_network`); returns its log."""
    from lerobot_roman.datasets.writing import quiet_lerobot_logging
    from lerobot_roman.training import bc

    quiet_lerobot_logging()
    bc.train_network([Path(d) for d in datasets], network, Path(run_dir), cfg,
                     init_from=None if init_from is None else Path(init_from), variant=variant, progress=False)
    return json.loads((Path(run_dir) / bc.LOG_FILE).read_text())


class Pipeline:
    """The job for one output folder and one :class:`RunConfig` (see the module docstring)."""

    def __init__(self, out: Path, config: RunConfig, workers: int | None = None, rerun: bool = True,
                 preset: str = "default"):
        if preset not in PRESETS:
            raise ValueError(f"unknown preset {preset!r}; valid: {', '.join(PRESETS)}")
        self.out = Path(out).absolute()
        self.config = config
        self.preset = preset
        self.workers = workers if workers is not None else min(2, os.cpu_count() or 1)
        self.rerun = rerun
        self.demos = self.out / "demos"
        self.logs = self.out / "logs"
        self.eval_dir = self.out / "eval"
        self.bc_dir = self.out / "bc"

    # ------------------------------------------------------------------------------------------------ layout
    def run_dir(self, network: str) -> Path:
        """Where a network's BC run goes (``experts``: the seven experts assembled)."""
        if network == "monolithic":
            return self.bc_dir / "monolithic"
        return self.bc_dir / "moe" / network

    def moe_checkpoint(self) -> Path:
        """The gating network's run: its checkpoint holds all eight networks."""
        from lerobot_roman.training.bc import CHECKPOINT

        return self.run_dir("gating") / CHECKPOINT

    def monolithic_checkpoint(self) -> Path:
        from lerobot_roman.training.bc import CHECKPOINT

        return self.run_dir("monolithic") / CHECKPOINT

    def policies(self) -> dict[str, Path]:
        """Evaluated checkpoints by result name."""
        out = {"roman": self.moe_checkpoint()}
        if self.config.monolithic:
            out["monolithic"] = self.monolithic_checkpoint()
        return out

    def rrd_path(self) -> Path:
        return self.out / "rerun" / RRD_NAME

    def train_bc_argv(self, variant: str) -> list[str]:
        """The ``lerobot-roman train-bc`` call that fits the same networks (one after the other)."""
        c = self.config
        argv = ["lerobot-roman", "train-bc", "--demos", str(self.demos), "--output", str(self.bc_dir / variant),
                "--variant", variant, "--batch-size", str(c.batch_size), "--eval-every", str(c.select_every),
                "--eval-episodes", str(c.select_episodes), "--noise-cm", f"{c.eval_noise_cm:g}",
                "--seed", str(1000 + c.seed)]
        if variant == "moe":
            argv += ["--steps", str(c.steps_expert), "--steps-gating", str(c.steps_gating)]
        else:
            argv += ["--steps", str(c.steps_monolithic)]
        return argv

    # ------------------------------------------------------------------------------------------------ plan
    def stages(self) -> list[Stage]:
        """Every stage with its completion status, in execution order (cheap: reads only small files)."""
        c = self.config
        st: list[Stage] = []
        missing = [s for s in spec.SKILLS if not _dataset_complete(self.demos / s, c.demos_per_skill)]
        gating_done = _dataset_complete(self.demos / "gating", c.demos_per_scenario * len(spec.SCENARIOS))
        demo_cmd = ["lerobot-roman", "demos", "--skill", "all", "--episodes", str(c.demos_per_skill), "--scenarios",
                    "S1..S7", "--per-scenario", str(c.demos_per_scenario), "--noise-cm", f"{c.demo_noise_cm:g}",
                    "--dart-sigma", f"{c.dart_sigma:g}", "--root", str(self.demos), "--seed", str(c.seed)]
        st.append(Stage("demos", not missing and gating_done,
                        f"{c.demos_per_skill} oracle demos per skill and {c.demos_per_scenario} per scenario S1..S7, "
                        f"DART σ={c.dart_sigma:g}, noise {c.demo_noise_cm:g} cm -> {self.demos}",
                        command=shlex.join(demo_cmd), info={"missing": missing, "gating": not gating_done}))
        moe_cmd = shlex.join(self.train_bc_argv("moe"))
        for name in (*spec.SKILLS, "gating"):
            cfg = c.bc_config(name)
            st.append(Stage(f"bc:{name}", _checkpoint_complete(self.run_dir(name)),
                            f"BC {name} ({cfg.steps} steps, batch {cfg.batch_size}, selection every "
                            f"{cfg.eval_every}) -> {self.run_dir(name)}", command=moe_cmd if name == spec.SKILLS[0]
                            else None, info={"network": name}))
        if c.monolithic:
            cfg = c.bc_config("monolithic")
            st.append(Stage("bc:monolithic", _checkpoint_complete(self.run_dir("monolithic")),
                            f"BC monolithic on every skill's demos ({cfg.steps} steps) -> {self.run_dir('monolithic')}",
                            command=shlex.join(self.train_bc_argv("monolithic")), info={"network": "monolithic"}))
        from lerobot_roman.training.eval_table import default_label

        for name, ckpt in self.policies().items():
            path = self.eval_dir / f"{name}.json"
            label = default_label("moe" if name == "roman" else "monolithic")
            argv = [f"--policy.path={ckpt}", "--episodes", str(c.eval_episodes), "--noise-cm", f"{c.eval_noise_cm:g}",
                    "--seed", str(c.eval_seed), "--label", label, "--out", str(self.eval_dir / name)]
            st.append(Stage(f"eval:{name}", _json_complete(path),
                            f"eval-table {name}: 7 skills + S1..S7, {c.eval_episodes} episodes per cell, "
                            f"{c.eval_noise_cm:g} cm -> {path}",
                            command=shlex.join(["lerobot-roman", "eval-table", *argv]),
                            info={"checkpoint": ckpt, "path": path, "name": name, "label": label}))
        st.append(Stage("table", False, f"write + print the table -> {self.out / 'eval_table.md'}"))
        if self.rerun:
            st.append(Stage("rerun", self.rrd_path().is_file(), f"one S7 rollout with expert weights -> "
                            f"{self.rrd_path()}", command=shlex.join(_rollout_argv(
                                self.moe_checkpoint(), self.rrd_path(), c.eval_noise_cm, c.eval_seed))))
        return st

    # ------------------------------------------------------------------------------------------------ config
    def check_config(self) -> None:
        """Refuse to continue a run folder that was started with other settings."""
        path = self.out / CONFIG_FILE
        if not path.is_file():
            return
        try:
            saved = json.loads(path.read_text())
        except ValueError as e:
            raise ValueError(f"{path} is not valid JSON ({e}); delete it or choose another --out") from e
        mine = self.config.to_dict()
        diff = {k: (saved.get(k), v) for k, v in mine.items() if saved.get(k) != v}
        if diff:
            changes = ", ".join(f"{k}: {a!r} -> {b!r}" for k, (a, b) in diff.items())
            quick = " (it was started with --quick: add --quick)" if saved == PRESETS["quick"].to_dict() else ""
            raise ValueError(
                f"{self.out} holds a run started with other settings ({changes}){quick}; pass the same options to "
                f"continue it, or choose another --out"
            )

    def save_config(self) -> None:
        self.out.mkdir(parents=True, exist_ok=True)
        (self.out / CONFIG_FILE).write_text(json.dumps(self.config.to_dict(), indent=2) + "\n")

    # ------------------------------------------------------------------------------------------------ run
    def run(self) -> dict:
        """Run every stage that is not done yet; returns ``{"results": [...], "seconds": {stage: s}, ...}``.

        SIGTERM is turned into an exception (in the main thread) so a killed run also stops its worker processes
        instead of leaving them writing into folders the resumed run will redo.
        """
        import signal
        import threading

        previous = None
        if threading.current_thread() is threading.main_thread():
            previous = signal.signal(signal.SIGTERM, _raise_on_sigterm)
        try:
            return self._run()
        finally:
            if previous is not None:
                signal.signal(signal.SIGTERM, previous)

    def _run(self) -> dict:
        self.check_config()
        self.save_config()
        self.logs.mkdir(parents=True, exist_ok=True)
        from lerobot_roman.datasets.writing import quiet_lerobot_logging

        quiet_lerobot_logging()
        stages = {s.name: s for s in self.stages()}
        seconds: dict[str, float] = {}
        t_all = time.perf_counter()

        def timed(name, fn, *a):
            t = time.perf_counter()
            out = fn(*a)
            seconds[name] = round(time.perf_counter() - t, 1)
            return out

        _say(f"[run] output folder {self.out}")
        todo = [s for s in stages.values() if not s.done and s.name != "table"]
        _say("[run] stages done: " + (", ".join(n for n, s in stages.items() if s.done) or "none")
             + "; to do: " + ", ".join(s.name for s in todo))
        timed("demos", self._demos, stages["demos"])
        timed("bc", self._bc, stages)
        results = timed("eval", self._eval, [s for s in stages.values() if s.name.startswith("eval:")])
        from lerobot_roman.training.eval_table import render_markdown, write_table

        command = "lerobot-roman run " + shlex.join(_cli_argv(self))
        write_table(results, self.out, command)
        if "rerun" in stages:
            timed("rerun", self._rerun, stages["rerun"])
        total = time.perf_counter() - t_all
        print("\n" + render_markdown(results, command), flush=True)
        _say(f"[run] done in {total / 60:.1f} min ({', '.join(f'{k} {v:.0f} s' for k, v in seconds.items())}); "
             f"table: {self.out / 'eval_table.md'}"
             + (f"; recording: {self.rrd_path()}" if self.rrd_path().is_file() else ""))
        return {"results": results, "seconds": seconds, "total_s": round(total, 1)}

    # demos -----------------------------------------------------------------------------------------------------
    def _demos(self, stage: Stage) -> None:
        if stage.done:
            return
        from lerobot_roman.datasets import generate

        c = self.config
        for leftover in [*self.out.glob(f".{self.demos.name}.partial-*"),
                         *(self.demos.glob(".*.partial-*") if self.demos.is_dir() else [])]:
            shutil.rmtree(leftover, ignore_errors=True)  # the generator's temporary folders of a killed run
        missing, gating = stage.info["missing"], stage.info["gating"]
        for name in [*missing, *(["gating"] if gating else [])]:
            if (self.demos / name).exists():
                raise RuntimeError(f"{self.demos / name} exists but is not a complete dataset of this run; remove it "
                                   f"(or choose another --out) and run again")
        _say(f"[demos] {len(missing)} skill datasets x {c.demos_per_skill} episodes"
             + (f" and the gating dataset ({c.demos_per_scenario} per scenario)" if gating else "") + f" -> {self.demos}")
        kw = dict(noise_cm=c.demo_noise_cm, seed=c.seed, progress=True, workers=self.workers, dart_sigma=c.dart_sigma)
        if not self.demos.exists():  # one worker pool for all of them; the folder appears when all are complete
            generate.generate_demo_set(self.demos, skills=missing or None, episodes=c.demos_per_skill,
                                       scenarios="all" if gating else None, per_scenario=c.demos_per_scenario, **kw)
            return
        for s in missing:
            generate.generate_skill_dataset(s, c.demos_per_skill, self.demos / s, **kw)
        if gating:
            generate.generate_gating_dataset(list(spec.SCENARIOS), c.demos_per_scenario, self.demos / "gating", **kw)

    # bc --------------------------------------------------------------------------------------------------------
    def _bc(self, stages: dict[str, Stage]) -> None:
        """The seven experts on ``workers`` processes, assembled; then the gating network here while the
        monolithic baseline trains in a worker."""
        todo = [s.info["network"] for n, s in stages.items() if n.startswith("bc:") and not s.done]
        if not todo:
            return
        experts = [s for s in spec.SKILLS if s in todo]
        _say(f"[bc] {len(todo)} networks to fit ({', '.join(todo)}), {self.workers} at a time")
        ctx = mp.get_context("forkserver")
        pool = cf.ProcessPoolExecutor(max_workers=max(1, self.workers), mp_context=ctx)
        try:
            self._bc_in(pool, todo, experts)
        except BaseException:
            for proc in list(getattr(pool, "_processes", {}).values()):  # a failure or a kill stops the workers too
                proc.terminate()
            pool.shutdown(wait=False, cancel_futures=True)
            raise
        pool.shutdown()

    def _bc_in(self, pool, todo: list[str], experts: list[str]) -> None:
        """The experts on ``pool``, assembled; the gating network here while the monolithic one trains there."""
        from lerobot_roman.training import bc

        c = self.config
        futures = {pool.submit(_train_one, [str(self.demos / s)], s, str(self.run_dir(s)), c.bc_config(s), None,
                               "moe"): s for s in experts}
        mono = None
        if "monolithic" in todo and self.workers >= 2:
            mono = pool.submit(_train_one, [str(self.demos / s) for s in spec.SKILLS], "monolithic",
                               str(self.run_dir("monolithic")), c.bc_config("monolithic"), None, "monolithic")
        for fut in cf.as_completed(futures):
            _report_network(futures[fut], fut.result())
        experts_ckpt = self.run_dir("experts") / bc.CHECKPOINT
        if "gating" in todo or not experts_ckpt.is_dir():
            parts = {s: self.run_dir(s) / bc.CHECKPOINT for s in spec.SKILLS}
            bc.assemble(parts[spec.SKILLS[0]], parts, experts_ckpt)
        if "gating" in todo:
            cfg = c.bc_config("gating")
            _say(f"[bc] gating network ({cfg.steps} steps; selection on S1..S7, {cfg.eval_episodes} episode(s) each)")
            _report_network("gating", _train_one([str(self.demos / "gating")], "gating",
                                                  str(self.run_dir("gating")), cfg, str(experts_ckpt), "moe"))
        if "monolithic" in todo:
            log = mono.result() if mono is not None else _train_one(
                [str(self.demos / s) for s in spec.SKILLS], "monolithic", str(self.run_dir("monolithic")),
                c.bc_config("monolithic"), None, "monolithic")
            _report_network("monolithic", log)

    # eval ------------------------------------------------------------------------------------------------------
    def _eval(self, stages: list[Stage]) -> list[dict]:
        from lerobot_roman.training.eval_table import evaluate

        c = self.config
        results = []
        self.eval_dir.mkdir(parents=True, exist_ok=True)
        for s in stages:
            path = s.info["path"]
            if not s.done:
                _say(f"[eval] {s.info['name']}: {s.info['checkpoint']}")
                r = evaluate(s.info["checkpoint"], "all", c.eval_episodes, c.eval_noise_cm, self.workers,
                             c.eval_seed, label=s.info["label"])
                r["policy_path"] = str(Path(s.info["checkpoint"]).relative_to(self.out))  # relative to --out
                _atomic_write(path, json.dumps(r, indent=2) + "\n")
            results.append(json.loads(path.read_text()))
        return results

    # rerun -----------------------------------------------------------------------------------------------------
    def _rerun(self, stage: Stage) -> None:
        if stage.done:
            return
        c = self.config
        final = self.rrd_path()
        final.parent.mkdir(parents=True, exist_ok=True)
        tmp = final.with_name(final.stem + ".partial.rrd")
        tmp.unlink(missing_ok=True)
        argv = _rollout_argv(self.moe_checkpoint(), tmp, c.eval_noise_cm, c.eval_seed)
        log = self.logs / "rerun_rollout.log"
        _say(f"[rerun] one S7 rollout -> {final} (log {log})")
        with open(log, "w") as f:
            rc = subprocess.run([sys.executable, "-m", "lerobot_roman.cli", *argv[1:]], stdout=f,
                                stderr=subprocess.STDOUT, env=_child_env(), check=False).returncode
        if rc != 0 or not tmp.is_file():
            raise RuntimeError(f"lerobot-roman rollout failed (exit {rc}); see {log}:\n{_tail(log)}")
        os.replace(tmp, final)


# --------------------------------------------------------------------------------------------------------------
# Helpers
# --------------------------------------------------------------------------------------------------------------
def _raise_on_sigterm(signum, frame):
    raise KeyboardInterrupt(f"terminated by signal {signum}")


def _report_network(name: str, log: dict) -> None:
    sel = next((e for e in log["curve"] if e["step"] == log["selected_step"]), log["curve"][-1])
    what = f"selection success {sel['success']:.2f}" if "success" in sel else "no selection rollouts"
    _say(f"[bc] {name}: step {log['selected_step']} kept ({what}; {log['seconds']:.0f} s)")


def _say(msg: str) -> None:
    print(msg, flush=True)


def _tail(path: Path, n: int = 15) -> str:
    try:
        return "\n".join(path.read_text(errors="replace").splitlines()[-n:])
    except OSError:
        return "(no log)"


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".partial")
    tmp.write_text(text)
    os.replace(tmp, path)


def _child_env() -> dict[str, str]:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "HF_HUB_OFFLINE": "1"}
    env.setdefault("MUJOCO_GL", "egl")
    env.setdefault("RERUN_ANALYTICS", "0")
    return env


def _rollout_argv(ckpt: Path, rrd: Path, noise_cm: float, seed: int) -> list[str]:
    return ["lerobot-roman", "rollout", f"--policy.path={ckpt}", "--task", "S7", "--episodes", "1",
            "--rrd", str(rrd), "--noise-cm", f"{noise_cm:g}", "--seed", str(seed)]


def _cli_argv(pipe: Pipeline) -> list[str]:
    """The ``lerobot-roman run`` options that reproduce ``pipe``'s settings (recorded in the table)."""
    c, argv = pipe.config, ["--out", str(pipe.out)]
    if pipe.preset == "quick":
        argv.append("--quick")
    base = PRESETS[pipe.preset]
    flags = {v: k for k, v in _FLAGS.items()}
    for f in dataclasses.fields(RunConfig):
        v = getattr(c, f.name)
        if v != getattr(base, f.name):
            argv += ["--no-monolithic"] if f.name == "monolithic" else [flags[f.name], f"{v:g}" if isinstance(v, float)
                                                                       else str(v)]
    if not pipe.rerun:
        argv.append("--no-rerun")
    return argv


# --------------------------------------------------------------------------------------------------------------
# CLI
# --------------------------------------------------------------------------------------------------------------
_OVERRIDES = {  # argparse dest -> type (each is a RunConfig field)
    "demos_per_skill": int, "demos_per_scenario": int, "demo_noise_cm": float, "dart_sigma": float,
    "steps_expert": int, "steps_gating": int, "steps_monolithic": int, "batch_size": int, "select_every": int,
    "select_episodes": int, "eval_episodes": int, "eval_noise_cm": float, "seed": int, "eval_seed": int,
}
_FLAGS = {f"--{k.replace('_', '-')}": k for k in _OVERRIDES} | {"--episodes": "eval_episodes",
                                                               "--noise-cm": "eval_noise_cm"}
_FLAGS = {k: v for k, v in _FLAGS.items() if k not in ("--eval-episodes", "--eval-noise-cm")}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    d, q = PRESETS["default"], PRESETS["quick"]
    parser.epilog = (
        "Stages: oracle demos with DART (OUT/demos) -> in-process BC of the 7 experts and the gating network, and of "
        "the monolithic baseline (OUT/bc) -> eval-table (OUT/eval_table.md) -> Rerun recording of one S7 rollout "
        "(OUT/rerun). Each finished stage is kept: after an interruption, run the same command again."
    )
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, metavar="DIR",
                        help=f"output folder (default {DEFAULT_OUT})")
    parser.add_argument("--quick", action="store_true",
                        help=f"a first look: {q.demos_per_skill} demos per skill, {q.demos_per_scenario} per scenario, "
                             f"{q.steps_expert}/{q.steps_gating} BC steps per expert/gating, {q.eval_episodes} episode "
                             f"per cell, no monolithic baseline (the policies are barely trained)")
    parser.add_argument("--episodes", dest="eval_episodes", type=int, default=None, metavar="N",
                        help=f"evaluation episodes per (task, σ) cell (default {d.eval_episodes})")
    parser.add_argument("--demos-per-skill", type=int, default=None, metavar="N",
                        help=f"oracle demonstrations per expert (default {d.demos_per_skill}, the paper's)")
    parser.add_argument("--demos-per-scenario", type=int, default=None, metavar="K",
                        help=f"gating demonstrations per scenario S1..S7 (default {d.demos_per_scenario}: N = 42)")
    parser.add_argument("--demo-noise-cm", type=float, default=None, metavar="L",
                        help=f"observation noise level while demonstrating, cm (default {d.demo_noise_cm:g})")
    parser.add_argument("--dart-sigma", type=float, default=None, metavar="S",
                        help=f"DART perturbation of the demonstrations' executed velocity (default {d.dart_sigma:g}; "
                             f"0: plain demonstrations)")
    parser.add_argument("--steps-expert", type=int, default=None, metavar="S",
                        help=f"BC steps per expert (default {d.steps_expert})")
    parser.add_argument("--steps-gating", type=int, default=None, metavar="S",
                        help=f"BC steps of the gating network (default {d.steps_gating})")
    parser.add_argument("--steps-monolithic", type=int, default=None, metavar="S",
                        help=f"BC steps of the monolithic baseline (default {d.steps_monolithic})")
    parser.add_argument("--batch-size", type=int, default=None, metavar="B",
                        help=f"BC batch size (default {d.batch_size})")
    parser.add_argument("--select-every", type=int, default=None, metavar="S",
                        help=f"BC steps between selection rollouts (default {d.select_every})")
    parser.add_argument("--select-episodes", type=int, default=None, metavar="N",
                        help=f"selection episodes per evaluation (default {d.select_episodes}; the gating network "
                             f"a fifth of it per scenario)")
    parser.add_argument("--noise-cm", dest="eval_noise_cm", type=float, default=None, metavar="L",
                        help=f"evaluation noise level, cm, the paper's model (default {d.eval_noise_cm:g}, its main "
                             f"setting)")
    parser.add_argument("--seed", type=int, default=None, help=f"first demonstration seed (default {d.seed})")
    parser.add_argument("--eval-seed", type=int, default=None,
                        help=f"first evaluation seed (default {d.eval_seed}; episode i uses eval-seed + i)")
    parser.add_argument("--no-monolithic", action="store_true", help="skip the monolithic baseline")
    parser.add_argument("--no-rerun", action="store_true", help="skip the Rerun recording")
    parser.add_argument("--workers", type=int, default=None, metavar="W",
                        help="worker processes for demos, BC and evaluation (default min(2, CPUs); results do not "
                             "depend on it)")
    parser.add_argument("--dry-run", action="store_true", help="list the stages, their status and commands; run nothing")


def config_from_args(args: argparse.Namespace) -> RunConfig:
    """The preset (default or ``--quick``) with the explicit options applied; validated."""
    config = PRESETS["quick" if args.quick else "default"]
    changes = {k: conv(getattr(args, k)) for k, conv in _OVERRIDES.items() if getattr(args, k, None) is not None}
    if args.no_monolithic:
        changes["monolithic"] = False
    config = dataclasses.replace(config, **changes)
    for k in ("demos_per_skill", "demos_per_scenario", "steps_expert", "steps_gating", "steps_monolithic",
              "batch_size", "select_every", "select_episodes", "eval_episodes"):
        if getattr(config, k) < 1:
            raise ValueError(f"--{k.replace('_', '-')} must be >= 1, got {getattr(config, k)}")
    for k in ("demo_noise_cm", "eval_noise_cm"):
        if not getattr(config, k) >= 0:
            raise ValueError(f"--{k.replace('_', '-')} must be >= 0 cm, got {getattr(config, k)}")
    if not 0 <= config.dart_sigma <= 1:
        raise ValueError(f"--dart-sigma must be in [0, 1] (action units), got {config.dart_sigma}")
    return config


def print_plan(pipe: Pipeline) -> None:
    for s in pipe.stages():
        status = "done" if s.done else "to do"
        if s.name == "table":
            status = "always"
        print(f"[{status:>5}] {s.name}: {s.what}")
        if s.command and not s.done:
            print(f"         $ {s.command}")


def run(args: argparse.Namespace) -> int:
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    pipe = Pipeline(args.out, config_from_args(args), workers=args.workers, rerun=not args.no_rerun,
                    preset="quick" if args.quick else "default")
    pipe.check_config()
    if args.dry_run:
        print(f"lerobot-roman run: plan for {pipe.out} ({'quick' if args.quick else 'default'} preset)")
        print_plan(pipe)
        return 0
    try:
        pipe.run()
    except RuntimeError as e:
        print(f"lerobot-roman run: error: {e}\n(fix the cause and run the same command again: finished stages are "
              f"kept)", file=sys.stderr)
        return 1
    return 0
