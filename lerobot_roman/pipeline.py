"""``lerobot-roman run``: the main job, end to end: demonstrations -> BC -> evaluation table -> Rerun recording.

Everything runs locally (no Hub account, no display) on embedded defaults sized for a 2-core CPU machine::

    lerobot-roman run                  # the full job (budgeted for ~20 min of an idle 2-core machine)
    lerobot-roman run --quick          # a first look (few demos, BC steps and episodes; ~3-4 min idle)
    lerobot-roman run --dry-run        # list the stages, what is already done and the commands

(Measured runs, on a machine shared with other jobs, are in ``benchmarks/results/``.)

Stages (each skips itself when its output exists and is complete, so a killed run continues where it stopped;
re-run the same command with the same ``--out``):

1. **demos**: scripted demonstrations as LeRobotDatasets (:mod:`lerobot_roman.datasets.generate`): ``N`` successful
   episodes per skill in ``OUT/demos/<skill>`` (the paper's N = 20) and ``K`` per scenario S1..S7 with the
   operator's expert weights in ``OUT/demos/gating`` (the paper's 6 per scenario, N = 42).
2. **bc**: behavioural cloning with ``lerobot-train``, exactly the runs ``lerobot-roman train-bc`` plans
   (:mod:`lerobot_roman.training.bc`): the seven experts one after the other, then the gating network with the
   experts frozen (``OUT/bc/moe/NN_<network>``, each run initialised from the previous one's checkpoint). On the
   second core meanwhile: the gating demonstrations (only the gating run needs them), then the paper's monolithic
   baseline on all the skill demonstrations (``train-bc --variant monolithic``, ``OUT/bc/monolithic``).
   Subprocess output goes to ``OUT/logs/``.
3. **eval**: ``lerobot-roman eval-table`` (:mod:`lerobot_roman.training.eval_table`) of both checkpoints on the
   seven skills (experts alone) and S1..S7 at σ = 0.5 cm, written to ``OUT/eval/<policy>.json``; with the baseline
   on, each core evaluates its own lane's checkpoint as soon as that lane's training is done. Then
   ``OUT/eval_table.md`` / ``OUT/eval_table.json`` in the paper's layout with the paper's numbers, printed at the
   end.
4. **rerun**: one S7 rollout of the ROMAN checkpoint with its expert-weight timelines, saved to
   ``OUT/rerun/S7_rollout.rrd`` by ``lerobot-roman rollout`` (:mod:`lerobot_roman.viz.rollout`; skipped with a
   message if that module is not installed). Open it with ``rerun OUT/rerun/S7_rollout.rrd``.

The settings a run was started with are kept in ``OUT/run_config.json``; continuing it with different settings is
refused (the message names the differences), so a resumed run never mixes outputs of two configurations.

Incomplete outputs: datasets are written atomically by the generator; a ``lerobot-train`` run counts as done only
once its final checkpoint exists (a partial run folder is removed and the run restarted); evaluation results and the
recording are written to a temporary name and renamed when complete.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import re
import shlex
import shutil
import subprocess
import sys
import threading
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

    Time on a 2-core CPU (measured, see ``benchmarks/results/``): a ``lerobot-train`` step is bound by
    LeRobotDataset's per-frame loading (~0.4 ms a frame, i.e. ~0.1 s per batch of 256), not by the small MLPs, and
    each run would spend ~9 CPU-seconds importing (the chain's runs start warm, see
    :mod:`lerobot_roman.training.warm`). The default budget fits the 20-minute main job: 600 x 256 per expert
    (~55 epochs of its ~2.8k frames), 1000 x 256 for the gating network (~10 epochs of ~25k frames) and 4500 x 256
    for the monolithic network (~55 epochs of the ~21k skill frames, trained in parallel with the ROMAN chain on
    the second core), and 5 evaluation episodes per cell (a failing scenario runs to its time limit). The README's
    results table uses ``lerobot-roman eval-table --episodes 100`` on the same checkpoints.
    """

    demos_per_skill: int = 20  # the paper's N = 20 per expert
    demos_per_scenario: int = 6  # the paper's N = 42 for the MN: 6 per scenario
    demo_noise_cm: float = 0.5  # the demonstrations see the same observation noise as the evaluation
    steps_expert: int = 600
    steps_gating: int = 1000
    steps_monolithic: int = 4500
    batch_size: int = 256
    eval_episodes: int = 5
    eval_noise_cm: float = 0.5  # the paper's main setting
    monolithic: bool = True
    seed: int = 0  # demonstrations use seeds seed, seed + 1, ...; training uses 1000 + seed
    eval_seed: int = 100_000  # evaluation episode i uses eval_seed + i (never a demonstration seed)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


PRESETS: dict[str, RunConfig] = {
    "default": RunConfig(),
    # A first look: every stage runs, on little data and few steps (the policies are barely trained).
    "quick": RunConfig(demos_per_skill=3, demos_per_scenario=1, steps_expert=50, steps_gating=100,
                       steps_monolithic=300, eval_episodes=1, monolithic=False),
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
    partial: Path | None = None  # an incomplete output that running the stage will remove first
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


def _checkpoint_complete(ckpt: Path) -> bool:
    return (ckpt / "model.safetensors").is_file() and (ckpt / "config.json").is_file()


def _json_complete(path: Path) -> bool:
    try:
        json.loads(path.read_text())
        return True
    except (OSError, ValueError):
        return False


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

    # ------------------------------------------------------------------------------------------------ layout
    def bc_args(self, variant: str) -> argparse.Namespace:
        """The ``lerobot-roman train-bc`` arguments of the ROMAN chain (``moe``) or of the monolithic baseline."""
        from lerobot_roman.training import bc

        return self._bc_parser(bc).parse_args(self.bc_argv(variant))

    @staticmethod
    def _bc_parser(bc) -> argparse.ArgumentParser:
        parser = argparse.ArgumentParser(prog="lerobot-roman train-bc")
        bc.add_arguments(parser)
        return parser

    def bc_argv(self, variant: str) -> list[str]:
        c = self.config
        argv = ["--demos", str(self.demos), "--output", str(self.out / "bc" / variant), "--variant", variant,
                "--batch-size", str(c.batch_size), "--seed", str(1000 + c.seed)]
        if variant == "moe":
            argv += ["--steps-expert", str(c.steps_expert), "--steps-gating", str(c.steps_gating)]
        else:
            argv += ["--steps-monolithic", str(c.steps_monolithic)]
        return argv

    def bc_runs(self) -> list[tuple[str, list[str], Path]]:
        """(network, lerobot-train command, run folder) of the ROMAN chain, as ``train-bc`` plans them."""
        from lerobot_roman.training import bc

        runs = bc.plan(self.bc_args("moe"))
        return [(name, cmd, Path(next(a for a in cmd if a.startswith("--output_dir=")).split("=", 1)[1]))
                for name, cmd in runs]

    def moe_checkpoint(self) -> Path:
        """The last run of the ROMAN chain (the gating network's): its checkpoint holds all eight networks."""
        return self.bc_runs()[-1][2] / "checkpoints" / "last" / "pretrained_model"

    def monolithic_checkpoint(self) -> Path:
        return self.out / "bc" / "monolithic" / "00_monolithic" / "checkpoints" / "last" / "pretrained_model"

    def policies(self) -> dict[str, Path]:
        """Evaluated checkpoints by result name."""
        out = {"roman": self.moe_checkpoint()}
        if self.config.monolithic:
            out["monolithic"] = self.monolithic_checkpoint()
        return out

    def rrd_path(self) -> Path:
        return self.out / "rerun" / RRD_NAME

    # ------------------------------------------------------------------------------------------------ plan
    def stages(self) -> list[Stage]:
        """Every stage with its completion status, in execution order (cheap: reads only small files)."""
        c = self.config
        st: list[Stage] = []
        missing = [s for s in spec.SKILLS if not _dataset_complete(self.demos / s, c.demos_per_skill)]
        st.append(Stage(
            "demos:skills", not missing,
            f"{c.demos_per_skill} scripted demos per skill, σ={c.demo_noise_cm:g} cm -> {self.demos}/<skill>",
            command=shlex.join(["lerobot-roman", "demos", "--skill", "all", "--episodes", str(c.demos_per_skill),
                                "--noise-cm", f"{c.demo_noise_cm:g}", "--root", str(self.demos),
                                "--seed", str(c.seed)]),
            info={"missing": missing}))
        gating = self.demos / "gating"
        st.append(Stage(
            "demos:gating", _dataset_complete(gating, c.demos_per_scenario * len(spec.SCENARIOS)),
            f"{c.demos_per_scenario} scripted demos per scenario S1..S7 (expert weights) -> {gating}",
            command=shlex.join(["lerobot-roman", "demos", "--scenarios", "S1..S7", "--per-scenario",
                                str(c.demos_per_scenario), "--noise-cm", f"{c.demo_noise_cm:g}",
                                "--root", str(gating), "--seed", str(c.seed)])))
        for name, cmd, run_dir in self.bc_runs():
            steps = c.steps_gating if name == "gating" else c.steps_expert
            ckpt = run_dir / "checkpoints" / "last" / "pretrained_model"
            done = _checkpoint_complete(ckpt)
            st.append(Stage(f"bc:{name}", done, f"lerobot-train {name} ({steps} steps, batch {c.batch_size}) -> "
                            f"{run_dir}", command=shlex.join(cmd),
                            partial=run_dir if run_dir.exists() and not done else None,
                            info={"run_dir": run_dir, "cmd": cmd, "steps": steps, "group": "moe"}))
        if c.monolithic:
            mono_dir = self.out / "bc" / "monolithic"
            done = _checkpoint_complete(self.monolithic_checkpoint())
            argv = self.bc_argv("monolithic")
            st.append(Stage("bc:monolithic", done,
                            f"merge the skill demos + lerobot-train monolithic ({c.steps_monolithic} steps) -> "
                            f"{mono_dir}", command=shlex.join(["lerobot-roman", "train-bc", *argv]),
                            partial=mono_dir if mono_dir.exists() and not done else None,
                            info={"argv": argv, "steps": c.steps_monolithic, "group": "monolithic",
                                  "run_dir": self.monolithic_checkpoint().parents[2],
                                  "cmd": [sys.executable, "-m", "lerobot_roman.cli", "train-bc", *argv]}))
        from lerobot_roman.training.eval_table import default_label

        for name, ckpt in self.policies().items():
            path = self.eval_dir / f"{name}.json"
            label = default_label("moe" if name == "roman" else "monolithic")
            argv = [f"--policy.path={ckpt}", "--episodes", str(c.eval_episodes), "--noise-cm", f"{c.eval_noise_cm:g}",
                    "--seed", str(c.eval_seed), "--label", label, "--out", str(self.eval_dir / name)]
            st.append(Stage(f"eval:{name}", _json_complete(path),
                            f"eval-table {name}: 7 skills + S1..S7, {c.eval_episodes} episodes per cell, "
                            f"σ={c.eval_noise_cm:g} cm -> {path}",
                            command=shlex.join(["lerobot-roman", "eval-table", *argv]),
                            info={"checkpoint": ckpt, "path": path, "name": name, "label": label,
                                  "cmd": [sys.executable, "-m", "lerobot_roman.cli", "eval-table", *argv, "--workers",
                                          "1"],
                                  "group": "moe" if name == "roman" else "monolithic",
                                  "episodes": c.eval_episodes * (spec.N_SKILLS + len(spec.SCENARIOS))}))
        st.append(Stage("table", False, f"write + print the table -> {self.out / 'eval_table.md'}"))
        if self.rerun:
            have_viz = _rollout_available()
            st.append(Stage("rerun", self.rrd_path().is_file(),
                            f"one S7 rollout with expert weights -> {self.rrd_path()}"
                            + ("" if have_viz else " (SKIPPED: lerobot_roman.viz.rollout is not installed)"),
                            command=shlex.join(_rollout_argv(self.moe_checkpoint(), self.rrd_path(),
                                                             c.eval_noise_cm, c.eval_seed)),
                            info={"available": have_viz}))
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

        SIGTERM is turned into an exception (in the main thread) so a killed run still stops its lerobot-train
        subprocesses instead of leaving them writing into folders the resumed run will restart.
        """
        import signal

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
        timed("demos", self._demos_skills, stages["demos:skills"])
        overlapped = self.config.monolithic and self.workers >= 2  # (then each lane evaluates within the bc stage)
        timed("bc + eval" if overlapped else "bc", self._bc, stages)
        results = timed("eval", self._eval, [s for s in stages.values() if s.name.startswith("eval:")])
        if overlapped and seconds["eval"] < 1:
            del seconds["eval"]
        from lerobot_roman.training.eval_table import render_markdown, write_table

        command = "lerobot-roman run " + shlex.join(_cli_argv(self))
        write_table(results, self.out, command)
        rerun_error = None
        if "rerun" in stages:
            try:
                timed("rerun", self._rerun, stages["rerun"])
            except RuntimeError as e:
                rerun_error = e
        total = time.perf_counter() - t_all
        print("\n" + render_markdown(results, command), flush=True)
        _say(f"[run] done in {total / 60:.1f} min ({', '.join(f'{k} {v:.0f} s' for k, v in seconds.items())}); "
             f"table: {self.out / 'eval_table.md'}"
             + (f"; recording: {self.rrd_path()}" if self.rrd_path().is_file() else ""))
        if rerun_error is not None:
            raise rerun_error
        return {"results": results, "seconds": seconds, "total_s": round(total, 1)}

    # demos -----------------------------------------------------------------------------------------------------
    def _demos_skills(self, stage: Stage) -> None:
        if stage.done:
            return
        from lerobot_roman.datasets import generate

        c = self.config
        # the generator's temporary folders of a killed run (it builds next to the target, then renames)
        leftovers = [*self.out.glob(f".{self.demos.name}.partial-*"),
                     *(self.demos.glob(".*.partial-*") if self.demos.is_dir() else [])]
        for leftover in leftovers:
            shutil.rmtree(leftover, ignore_errors=True)
        missing = stage.info["missing"]
        for s in missing:
            if (self.demos / s).exists():
                raise RuntimeError(
                    f"{self.demos / s} exists but is not a complete {c.demos_per_skill}-episode dataset; remove it "
                    f"(or choose another --out) and run again"
                )
        _say(f"[demos] {len(missing)} skill datasets x {c.demos_per_skill} episodes -> {self.demos}")
        if not self.demos.exists():  # one worker pool for all of them; the folder appears when all are complete
            kw = dict(noise_cm=c.demo_noise_cm, seed=c.seed, progress=True, workers=self.workers)
            if hasattr(generate, "generate_demo_set"):  # skills only: the gating demos are made during BC
                generate.generate_demo_set(self.demos, skills=missing, episodes=c.demos_per_skill, scenarios=None,
                                           **kw)
            else:
                generate.generate_skill_datasets(missing, c.demos_per_skill, self.demos, **kw)
        else:
            for s in missing:
                generate.generate_skill_dataset(s, c.demos_per_skill, self.demos / s, noise_cm=c.demo_noise_cm,
                                                seed=c.seed, progress=True, workers=self.workers)

    def _demos_gating(self, workers: int, progress: bool) -> None:
        from lerobot_roman.datasets import generate

        c = self.config
        root = self.demos / "gating"
        for leftover in self.demos.glob(".gating.partial-*"):
            shutil.rmtree(leftover, ignore_errors=True)
        if root.exists():
            raise RuntimeError(f"{root} exists but is not a complete gating dataset; remove it and run again")
        generate.generate_gating_dataset(list(spec.SCENARIOS), c.demos_per_scenario, root, noise_cm=c.demo_noise_cm,
                                         seed=c.seed, progress=progress, workers=workers)

    # bc (+ the gating demos while the experts train, + each evaluation as soon as its checkpoint exists) --------
    def _bc(self, stages: dict[str, Stage]) -> None:
        """Lane 1: the ROMAN chain (bc:<skill> x 7, then bc:gating once the gating demos exist). Lane 2: the gating
        demos (only the last run of lane 1 needs them), then the monolithic baseline. With the baseline on, each lane
        then evaluates its own checkpoint (one worker each), so a core freed by the shorter lane starts evaluating
        instead of waiting for the other lane's training."""
        bc_todo = [s for n, s in stages.items() if n.startswith("bc:") and not s.done]
        gating_demos = stages["demos:gating"]
        evals = {s.info["group"]: s for n, s in stages.items() if n.startswith("eval:") and not s.done}
        overlap = self.config.monolithic and self.workers >= 2  # else: evaluate after BC with the worker pool
        if not bc_todo and gating_demos.done and not (overlap and evals):
            return
        for s in bc_todo:
            if s.partial is not None:
                _say(f"[bc] removing the incomplete {s.partial} (a killed run) to restart it")
                shutil.rmtree(s.partial)
        lanes = [[s for s in bc_todo if s.info["group"] == "moe"],
                 ([] if gating_demos.done else [gating_demos]) + [s for s in bc_todo if s.info["group"] == "monolithic"]]
        if overlap:
            for lane, group in zip(lanes, ("moe", "monolithic"), strict=True):
                if group in evals:
                    lane.append(evals[group])
        if bc_todo:
            _say(f"[bc] {len(bc_todo)} lerobot-train runs ({', '.join(s.name[3:] for s in bc_todo)}); logs in "
                 f"{self.logs}")
        if not gating_demos.done:
            _say(f"[demos] gating dataset ({self.config.demos_per_scenario} per scenario S1..S7) -> "
                 f"{self.demos / 'gating'}, generated while the experts train")
        if overlap and evals:
            _say(f"[eval] {', '.join(evals)}: each evaluated (one worker) as soon as its training lane is done")
        _BCRunner(self, lanes).run()
        gating_demos.done = True
        for s in evals.values():
            s.done = s.done or _json_complete(s.info["path"])

    def _finish_eval(self, stage: Stage) -> None:
        """Keep the eval-table result of a subprocess run as ``OUT/eval/<name>.json``."""
        table = self.eval_dir / stage.info["name"] / "eval_table.json"
        result = json.loads(table.read_text())["results"][0]
        _atomic_write(stage.info["path"], json.dumps(result, indent=2) + "\n")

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
                _atomic_write(path, json.dumps(r, indent=2) + "\n")
            results.append(json.loads(path.read_text()))
        return results

    # rerun -----------------------------------------------------------------------------------------------------
    def _rerun(self, stage: Stage) -> None:
        if stage.done:
            return
        if not stage.info["available"]:
            _say("[rerun] skipped: lerobot_roman.viz.rollout is not installed, so no .rrd recording was made")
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
# BC runner: the ROMAN chain and the monolithic run side by side, with one progress bar
# --------------------------------------------------------------------------------------------------------------
_PROGRESS = re.compile(rb"(\d+)/(\d+) \[")


class _BCRunner:
    """Runs lanes of stages side by side (one thread each) under one progress bar of BC steps.

    ``bc:*`` and ``eval:*`` stages are child processes (lerobot-train / ``lerobot-roman eval-table --workers 1``,
    output in ``OUT/logs/<bc|eval>_<name>.log``), forked warm by :class:`lerobot_roman.training.warm.WarmLauncher`
    so that each of the eight lerobot-train runs of the chain skips LeRobot's ~9 CPU-s of imports; ``demos:gating`` runs the generator in this process; ``bc:gating`` waits
    until the gating demos exist. The first failure stops every lane (running subprocesses are terminated) and is
    raised as a RuntimeError with the end of the failed stage's log.
    """

    def __init__(self, pipe: Pipeline, lanes: list[list[Stage]]):
        self.pipe = pipe
        self.lanes = [lane for lane in lanes if lane]
        self.stages = [s for lane in self.lanes for s in lane if s.name.startswith("bc:")]
        self.procs: list = []  # subprocess.Popen | warm.WarmProcess
        self.launcher = None  # a warm.WarmLauncher, started with the first `python -m` stage
        self.current: dict[int, tuple[Stage, Path]] = {}
        self.finished: set[str] = set()
        self.errors: list[str] = []
        self.lock = threading.Lock()
        self.gating_demos_ready = threading.Event()
        if not any(s.name == "demos:gating" for lane in self.lanes for s in lane):
            self.gating_demos_ready.set()

    def _cmd(self, stage: Stage) -> list[str]:
        return list(stage.info["cmd"])

    def _lane(self, i: int, stages: list[Stage]) -> None:
        try:
            for s in stages:
                if self.errors:
                    return
                if s.name == "demos:gating":
                    t = time.perf_counter()
                    self.pipe._demos_gating(workers=1, progress=False)
                    self.gating_demos_ready.set()
                    _say(f"[demos] gating dataset written in {time.perf_counter() - t:.0f} s")
                    continue
                if s.name == "bc:gating":
                    while not self.gating_demos_ready.wait(0.5):
                        if self.errors:
                            return
                self._run_one(i, s)
        except Exception as e:  # noqa: BLE001  (reported by run() in the main thread)
            with self.lock:
                self.errors.append(f"{type(e).__name__}: {e}")

    def _run_one(self, i: int, s: Stage) -> None:
        kind, name = s.name.split(":", 1)
        log = self.pipe.logs / f"{kind}_{name}.log"
        with self.lock:
            if self.errors:
                return
            proc = self._start(self._cmd(s), log)
            self.procs.append(proc)
            self.current[i] = (s, log)
        rc = proc.wait()
        with self.lock:
            self.current.pop(i, None)
            if rc != 0:
                if not self.errors:  # (a run terminated because another failed is not a second error)
                    what = "lerobot-train" if kind == "bc" else "eval-table"
                    self.errors.append(f"{what} for {name!r} failed (exit {rc}); see {log}:\n"
                                       f"{_tail(log)}\n  command: {s.command}")
                return
        if kind == "eval":
            self.pipe._finish_eval(s)
        with self.lock:
            self.finished.add(s.name)

    def _start(self, cmd: list[str], log: Path):
        """``python -m`` commands (lerobot-train, lerobot-roman) start warm (forked from a process that has already
        imported them, see :mod:`lerobot_roman.training.warm`); anything else as a plain subprocess."""
        from lerobot_roman.training import warm

        if warm.python_module(cmd) is not None:
            if self.launcher is None:
                self.launcher = warm.WarmLauncher(_child_env())
            log.write_bytes(b"")
            return self.launcher.start(cmd, log)
        with open(log, "wb") as f:
            return subprocess.Popen(cmd, stdout=f, stderr=subprocess.STDOUT, env=_child_env())

    def _steps_done(self) -> int:
        done = sum(s.info["steps"] for s in self.stages if s.name in self.finished)
        for s, log in list(self.current.values()):
            if s.name.startswith("bc:"):
                done += min(_log_progress(log), s.info["steps"])
        return done

    def _status(self) -> str:
        parts = [f"{len([n for n in self.finished if n.startswith('bc:')])}/{len(self.stages)} runs done"]
        for s, log in list(self.current.values()):
            if s.name.startswith("eval:"):
                parts.append(f"{s.name} {_log_progress(log)}/{s.info['episodes']} episodes")
            else:
                parts.append(f"training {s.name[3:]}")
        return "; ".join(parts)

    def run(self) -> None:
        from tqdm import tqdm

        threads = [threading.Thread(target=self._lane, args=(i, lane), daemon=True)
                   for i, lane in enumerate(self.lanes)]
        bar = tqdm(total=sum(s.info["steps"] for s in self.stages), desc="bc", unit="step", dynamic_ncols=True)
        try:
            for t in threads:
                t.start()
            shown = None
            while any(t.is_alive() for t in threads):
                time.sleep(0.5)
                now = (self._steps_done(), self._status())
                if now != shown:  # (redraw on change only: keeps a log file of a long run short)
                    bar.n = now[0]
                    bar.set_postfix_str(now[1], refresh=False)
                    bar.refresh()
                    shown = now
                if self.errors:
                    self._kill()
            bar.n = self._steps_done()
            bar.refresh()
        except BaseException:
            self._kill()
            raise
        finally:
            bar.close()
        if self.errors:
            raise RuntimeError("\n".join(self.errors))

    def _kill(self) -> None:
        with self.lock:
            for p in self.procs:
                if p.poll() is None:
                    p.terminate()


def _log_progress(log: Path) -> int:
    """The step count of lerobot-train's tqdm bar (``123/1200 [``) at the end of its log."""
    try:
        with open(log, "rb") as f:
            f.seek(max(0, log.stat().st_size - 4096))
            hits = _PROGRESS.findall(f.read())
        return int(hits[-1][0]) if hits else 0
    except OSError:
        return 0


# --------------------------------------------------------------------------------------------------------------
# Helpers
# --------------------------------------------------------------------------------------------------------------
def _raise_on_sigterm(signum, frame):
    raise SystemExit(128 + signum)


def _say(msg: str) -> None:
    print(msg, flush=True)


def _tail(path: Path, n: int = 15) -> str:
    try:
        text = path.read_text(errors="replace").replace("\r", "\n")
    except OSError:
        return "(no log)"
    lines = [ln for ln in text.splitlines() if ln.strip() and "Training:" not in ln]
    return "\n".join("    " + ln for ln in lines[-n:])


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".partial")
    tmp.write_text(text)
    os.replace(tmp, path)


def _child_env() -> dict[str, str]:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "HF_HUB_OFFLINE": "1"}
    env.setdefault("MUJOCO_GL", "egl")
    env.setdefault("RERUN_ANALYTICS", "0")
    return env


def _rollout_available() -> bool:
    import importlib.util

    try:
        return importlib.util.find_spec("lerobot_roman.viz.rollout") is not None
    except ModuleNotFoundError:
        return False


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
    "demos_per_skill": int, "demos_per_scenario": int, "demo_noise_cm": float, "steps_expert": int,
    "steps_gating": int, "steps_monolithic": int, "batch_size": int, "eval_episodes": int, "eval_noise_cm": float,
    "seed": int, "eval_seed": int,
}
_FLAGS = {f"--{k.replace('_', '-')}": k for k in _OVERRIDES} | {"--episodes": "eval_episodes",
                                                               "--noise-cm": "eval_noise_cm"}
_FLAGS = {k: v for k, v in _FLAGS.items() if k not in ("--eval-episodes", "--eval-noise-cm")}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    d, q = PRESETS["default"], PRESETS["quick"]
    parser.epilog = (
        "Stages: scripted demos (OUT/demos) -> lerobot-train BC of the 7 experts and the gating network, and of the "
        "monolithic baseline (OUT/bc, logs in OUT/logs) -> eval-table (OUT/eval_table.md) -> Rerun recording of one "
        "S7 rollout (OUT/rerun). Each finished stage is kept: after an interruption, run the same command again."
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
                        help=f"scripted demonstrations per expert (default {d.demos_per_skill}, the paper's)")
    parser.add_argument("--demos-per-scenario", type=int, default=None, metavar="K",
                        help=f"gating demonstrations per scenario S1..S7 (default {d.demos_per_scenario}: N = 42)")
    parser.add_argument("--demo-noise-cm", type=float, default=None, metavar="σ",
                        help=f"observation noise while demonstrating, cm (default {d.demo_noise_cm:g})")
    parser.add_argument("--steps-expert", type=int, default=None, metavar="S",
                        help=f"BC steps per expert (default {d.steps_expert})")
    parser.add_argument("--steps-gating", type=int, default=None, metavar="S",
                        help=f"BC steps of the gating network (default {d.steps_gating})")
    parser.add_argument("--steps-monolithic", type=int, default=None, metavar="S",
                        help=f"BC steps of the monolithic baseline (default {d.steps_monolithic})")
    parser.add_argument("--batch-size", type=int, default=None, metavar="B",
                        help=f"BC batch size (default {d.batch_size})")
    parser.add_argument("--noise-cm", dest="eval_noise_cm", type=float, default=None, metavar="σ",
                        help=f"evaluation noise, cm (default {d.eval_noise_cm:g}, the paper's main setting)")
    parser.add_argument("--seed", type=int, default=None, help=f"first demonstration seed (default {d.seed})")
    parser.add_argument("--eval-seed", type=int, default=None,
                        help=f"first evaluation seed (default {d.eval_seed}; episode i uses eval-seed + i)")
    parser.add_argument("--no-monolithic", action="store_true", help="skip the monolithic baseline")
    parser.add_argument("--no-rerun", action="store_true", help="skip the Rerun recording")
    parser.add_argument("--workers", type=int, default=None, metavar="W",
                        help="worker processes for demos and evaluation (default min(2, CPUs); results do not "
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
              "batch_size", "eval_episodes"):
        if getattr(config, k) < 1:
            raise ValueError(f"--{k.replace('_', '-')} must be >= 1, got {getattr(config, k)}")
    for k in ("demo_noise_cm", "eval_noise_cm"):
        if not getattr(config, k) >= 0:
            raise ValueError(f"--{k.replace('_', '-')} must be >= 0 cm, got {getattr(config, k)}")
    return config


def print_plan(pipe: Pipeline) -> None:
    for s in pipe.stages():
        status = "done" if s.done else ("to do (incomplete output will be removed)" if s.partial else "to do")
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
