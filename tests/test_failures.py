"""``lerobot-roman failures`` (:mod:`lerobot_roman.training.failures`): the report of a policy that fails, under the
paper's noise model and under a held offset. A randomly initialised checkpoint and a 5-decision time limit make every
episode a timeout quickly."""

from __future__ import annotations

import numpy as np
from checkpoints import save_checkpoint  # tests/ is on sys.path (conftest)

from lerobot_roman import env as lab_env
from lerobot_roman import spec
from lerobot_roman.training import failures


def _analyse(tmp_path, monkeypatch, noise_model: str) -> dict:
    make = lab_env.make_env
    monkeypatch.setattr(lab_env, "make_env", lambda task, **kw: make(task, **{**kw, "max_episode_steps": 5}))
    policy = failures.load_policy(save_checkpoint(tmp_path / noise_model), "push_button")
    return failures.analyse(policy, "push_button", [3, 4], 0.5, noise_model)


def test_a_held_offset_is_reported_per_failed_episode(tmp_path, monkeypatch):
    rep = _analyse(tmp_path, monkeypatch, "bias")
    assert rep["noise_model"] == "bias" and rep["ends"]["timeout"] == 2
    offsets = [e["held_offset_cm"] for e in rep["failed_episodes"]]
    for held in offsets:
        assert list(held) == list(spec.EXTERO_POINTS)
        v = np.array(list(held.values()))
        assert v.shape == (len(spec.EXTERO_POINTS), 3) and np.all(np.abs(v) <= 0.5) and np.any(v != 0)
    assert offsets[0] != offsets[1]  # drawn per episode
    assert "(bias noise model)" in failures.render_markdown(rep).splitlines()[0]


def test_the_papers_model_reports_no_offset(tmp_path, monkeypatch):
    rep = _analyse(tmp_path, monkeypatch, "paper")
    assert rep["ends"]["timeout"] == 2 and all("held_offset_cm" not in e for e in rep["failed_episodes"])
    assert failures.render_markdown(rep).splitlines()[0] == "# Failure report: push_button at 0.5 cm"
