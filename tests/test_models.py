"""The releases committed under ``models/`` load as LeRobot policies and run, right after install."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from lerobot_roman.hub import card_metadata
from lerobot_roman.training import eval_table

MODELS = Path(__file__).resolve().parents[1] / "models"
# the policy releases (models/roman_vision, the pose estimator, has its own test below)
RELEASES = sorted(p for p in MODELS.iterdir() if (p / "config.json").is_file()
                  and json.loads((p / "config.json").read_text()).get("type") == "roman_moe") if MODELS.is_dir() else []


def test_the_stage_two_roman_and_its_monolithic_baseline_are_released():
    assert {p.name for p in RELEASES} >= {"roman_moe_stage2", "monolithic_stage2"}


@pytest.mark.parametrize("release", RELEASES, ids=lambda p: p.name)
def test_a_release_loads_says_how_it_was_made_and_runs(release):
    from lerobot.policies.factory import make_pre_post_processors

    from lerobot_roman.policies.roman_moe import RomanMoePolicy

    card = (release / "README.md").read_text()
    assert "lerobot-roman run" in card and "roman_moe" in card_metadata(card)["tags"]
    policy = RomanMoePolicy.from_pretrained(release)
    assert "gating" in policy.config.finetuned_networks or "monolithic" in policy.config.finetuned_networks
    make_pre_post_processors(policy.config, pretrained_path=str(release))
    r = eval_table.evaluate(release, ["S1"], episodes=1, noise_cm=0.5, workers=1, max_steps=12, progress=False)
    assert r["cells"][0]["episodes"] == 1


def test_the_released_pose_estimator_drives_the_labs_vision_mode():
    import numpy as np

    from lerobot_roman.env import make_env

    card = (MODELS / "roman_vision" / "README.md").read_text()
    assert "lerobot-roman vision-train" in card and "vision-calibrate" in card
    env = make_env("S2", exteroception="vision", vision_checkpoint=str(MODELS / "roman_vision"), vision_unseen="guess",
                   disable_env_checker=True)
    obs, _ = env.reset(seed=0)
    true = env.unwrapped.true_environment_state()[:27].reshape(-1, 3)
    err = np.linalg.norm(obs["environment_state"][:27].reshape(-1, 3) - true, axis=1)
    assert np.median(err) < 0.02  # most of the nine points within 2 cm at the first frame
    env.close()


def test_the_committed_vision_table_resumes_under_its_own_key_and_the_retake_rule_is_another():
    """The journal of the table through vision (rule off) keeps its key now that the observer has an opt-in rule;
    the rule on is another key, so its episodes never mix with the rule-off ones."""
    journal = MODELS.parent / "benchmarks" / "results" / "vision" / "table_n100" / "release" / "episodes.jsonl"
    keys = {json.loads(line)["fingerprint"] for line in journal.read_text().splitlines()}
    args = (MODELS / "roman_moe_stage2", False, False, "paper", str(MODELS / "roman_vision"), "scene", None, None)
    assert keys == {eval_table.episode_fingerprint(*args)}
    rule = eval_table.episode_fingerprint(*args, vision_rules=("retake_refuted",))
    assert rule not in keys  # and the table with the rule resumes under its key (`--vision-rules retake_refuted`)
    retake = journal.parent.parent / "retake" / "episodes.jsonl"
    assert {json.loads(line)["fingerprint"] for line in retake.read_text().splitlines()} == {rule}
    assert eval_table.episode_fingerprint(*args, vision_rules=("retake_refuted", "retake_refuted")) == rule
    with pytest.raises(ValueError, match="need --vision-checkpoint"):
        eval_table.evaluate(MODELS / "roman_moe_stage2", ["S1"], episodes=1, vision_rules=["retake_refuted"])
