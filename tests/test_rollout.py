"""LeRobot's deployment CLI with the lab: ``lerobot-rollout --robot.type=roman_lab`` (base and dagger strategies) and
``lerobot-roman dagger --corrections`` taking the dagger strategy's correction episodes."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from checkpoints import save_checkpoint  # tests/ is on sys.path (conftest)

from lerobot_roman import spec

ENV = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}


@pytest.fixture(scope="module")
def ckpt(tmp_path_factory) -> Path:
    return save_checkpoint(tmp_path_factory.mktemp("rollout_ckpt") / "pretrained_model", trained=tuple(spec.SKILLS))


@pytest.mark.parametrize("task,mode", [("pick_place", "pick_place"), ("S2", "blend")])
def test_base_strategy_drives_the_lab(ckpt, task, mode, tmp_path):
    """As a user runs it: the policy reads the robot's 38 floats (split back into state and environment state by
    its preprocessor) and its 4 actions step the lab; a gating task needs no operator weights from a policy."""
    cmd = [sys.executable, "-m", "lerobot.scripts.lerobot_rollout", "--robot.type=roman_lab", f"--robot.task={task}",
           f"--policy.path={ckpt}", f"--policy.mode={mode}", "--strategy.type=base", "--duration=3", "--fps=100",
           "--return_to_initial_position=false"]
    code = "import sys; from lerobot.scripts.lerobot_rollout import main; sys.argv = sys.argv[1:]; main()"
    run = subprocess.run([sys.executable, "-c", code, *cmd[2:]], cwd=tmp_path, env=ENV, capture_output=True,
                         text=True, timeout=300)
    out = run.stdout + run.stderr
    assert run.returncode == 0, out[-3000:]
    assert "action_keys=4" in out
    decisions = int(out.split("roman_lab disconnected: ")[1].split(" decisions")[0])
    assert decisions > 20, out[-2000:]  # it drove the lab (3 s at up to 100 Hz)


def _the_person(script: list[tuple[str, int]]):
    """A stand-in for the person at lerobot-rollout's DAgger keyboard: after each (event, decisions) of ``script``
    it waits until the robot has taken that many more decisions, then sends the next event."""

    def init(events, cfg):
        from lerobot_roman.robot import get_session

        stop = threading.Event()

        def play():
            robot = None
            while robot is None and not stop.is_set():
                try:
                    robot = get_session("default", who="the test's person")
                except Exception:  # noqa: BLE001 - the robot is not connected yet
                    time.sleep(0.01)
            for event, wait in script:
                start = robot.total_steps
                while robot.total_steps < start + wait and not stop.is_set():
                    time.sleep(0.002)
                events.request_transition(event)
                time.sleep(0.05)

        threading.Thread(target=play, daemon=True).start()

        class Listener:
            def stop(self):
                stop.set()

        return Listener()

    return init


def test_dagger_strategy_records_corrections_that_dagger_retrains_on(ckpt, tmp_path, monkeypatch, capsys):
    """lerobot-rollout's dagger strategy, roman_scripted standing in for the person: each correction window becomes
    an episode of intervention frames (the oracle's commands); `lerobot-roman dagger --corrections` appends them as
    the next round of the aggregated LeRobotDataset, which loads with the same features, and refits."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot.rollout.strategies import dagger as rollout_dagger
    from lerobot.scripts import lerobot_rollout

    from lerobot_roman.cli import main
    from lerobot_roman.datasets.generate import generate_skill_dataset

    corr = tmp_path / "corrections"
    script = [("pause_resume", 10), ("correction", 0), ("correction", 25), ("pause_resume", 0),
              ("pause_resume", 10), ("correction", 0), ("correction", 15), ("pause_resume", 0)]
    monkeypatch.setattr(rollout_dagger, "_init_dagger_keyboard", _the_person(script))
    monkeypatch.setattr(sys, "argv", [
        "lerobot-rollout", "--robot.type=roman_lab", "--robot.task=push_button", f"--policy.path={ckpt}",
        "--policy.mode=push_button", "--strategy.type=dagger", "--strategy.num_episodes=2",
        "--strategy.smooth_handover=false", "--teleop.type=roman_scripted", "--dataset.repo_id=local/rollout_corr",
        f"--dataset.root={corr}", "--dataset.single_task=push_button", "--dataset.fps=10", "--dataset.video=false",
        "--dataset.push_to_hub=false", "--dataset.no_stamp=true", "--fps=200", "--duration=60",
        "--return_to_initial_position=false", "--play_sounds=false"])
    lerobot_rollout.main()
    rec = LeRobotDataset("local/rollout_corr", root=corr)
    assert rec.num_episodes == 2 and rec.meta.features[spec.OBS_STATE_KEY]["names"] == list(spec.ROBOT_OBS_KEYS)
    assert bool(np.all([bool(rec[i]["intervention"]) for i in range(rec.num_frames)]))

    demos = tmp_path / "demos"
    generate_skill_dataset("push_button", 2, demos, noise_cm=0.5, seed=0, progress=False)
    root = tmp_path / "dagger"
    argv = ["dagger", f"--policy.path={ckpt}", "--target", "push_button", "--dataset", str(demos), "--root", str(root),
            "--corrections", str(corr), "--steps", "20", "--eval-every", "10", "--eval-episodes", "1", "--quiet"]
    assert main(argv) == 0
    log = json.loads((root / "dagger.json").read_text())
    assert [r["round"] for r in log["rounds"]] == [0] and log["rounds"][0]["corrections"] == str(corr)
    assert log["rounds"][0]["frames_labelled"] == rec.num_frames and log["rounds"][0]["learner_success"] is None
    agg = LeRobotDataset("local/dataset", root=root / "dataset")
    src = LeRobotDataset("local/demos", root=demos)
    assert agg.num_episodes == src.num_episodes + 2 and agg.meta.features == src.meta.features
    first = agg[src.num_frames]  # the first correction frame: the robot's floats split, the person's command
    np.testing.assert_allclose(np.concatenate([first[spec.OBS_STATE_KEY], first[spec.OBS_ENV_STATE_KEY]]),
                               rec[0][spec.OBS_STATE_KEY], rtol=0, atol=0)
    np.testing.assert_allclose(first[spec.ACTION_KEY], rec[0][spec.ACTION_KEY], rtol=0, atol=0)
    assert (root / "checkpoints" / "last" / "pretrained_model" / "model.safetensors").is_file()
    side = json.loads((root / "dataset" / spec.ROMAN_META_FILE).read_text())
    assert side["dagger_rounds"][0]["corrections"] == str(corr)

    capsys.readouterr()  # the same folder twice: a clear error, nothing written
    before = sorted(p.name for p in root.iterdir())
    assert main(argv) == 2
    assert "was appended in round 0 already" in capsys.readouterr().err
    assert sorted(p.name for p in root.iterdir()) == before


def test_corrections_that_cannot_label_the_network_are_refused(tmp_path):
    from lerobot_roman.training.dagger import load_corrections

    with pytest.raises(ValueError, match="not a LeRobotDataset"):
        load_corrections(tmp_path, "push")
    (tmp_path / "meta").mkdir()
    feats = {spec.OBS_STATE_KEY: {"names": list(spec.OBS_NAMES)}, spec.ACTION_KEY: {"names": list(spec.ACTION_NAMES)}}
    (tmp_path / "meta" / "info.json").write_text(json.dumps({"features": feats}))
    with pytest.raises(ValueError, match="roman_lab robot's 38 keys"):  # e.g. a ROMAN dataset, not a rollout's
        load_corrections(tmp_path, "push")
    feats = {spec.OBS_STATE_KEY: {"names": list(spec.ROBOT_OBS_KEYS)},
             spec.ACTION_KEY: {"names": list(spec.ROBOT_ACTION_KEYS)}, "intervention": {"names": None}}
    (tmp_path / "meta" / "info.json").write_text(json.dumps({"features": feats}))
    with pytest.raises(ValueError, match="no expert weights"):
        load_corrections(tmp_path, "gating")
