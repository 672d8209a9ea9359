"""Rerun views: ``lerobot-roman viz`` (dataset replays) and ``lerobot-roman rollout`` (live), read back from the .rrd.

Every recording is written to a file and read back with ``rerun.experimental.RrdReader``; nothing needs a display.
One smoke test renders a screenshot with the headless viewer (``rerun --headless``, software Vulkan from the apt
package ``mesa-vulkan-drivers``) and is skipped when that viewer cannot start.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
import rerun as rr
import torch
from rerun.experimental import RrdReader

from lerobot_roman import cli, spec
from lerobot_roman.viz import blueprint as bp
from lerobot_roman.viz.scene3d import LabGeometry

torch.set_num_threads(1)
MOVING_BODIES = ("panda0_link1", "panda0_link7", "panda0_leftfinger", "drawer", "lid", "vial", "door", "rack",
                 "belt", "button")


# ----------------------------------------------------------------------------------------------------------------
# Reading .rrd files
# ----------------------------------------------------------------------------------------------------------------
def table(rrd: Path, entity: str, component: str, static: bool = False) -> pa.Table | None:
    """All rows of one component of one entity (chunks concatenated), in logging order (frame_index, row id)."""
    chunks = RrdReader(str(rrd)).stream().filter(content=entity, is_static=static, components=component)
    batches = [c.to_record_batch() for c in chunks]
    if not batches:
        return None
    t = pa.Table.from_batches(batches) if len({b.schema for b in batches}) == 1 else pa.concat_tables(
        [pa.Table.from_batches([b]) for b in batches], promote_options="default")
    if static or bp.TIMELINE_FRAME not in t.column_names:
        return t
    return t.sort_by([(bp.TIMELINE_FRAME, "ascending"), ("rerun.controls.RowId", "ascending")])


def values(rrd: Path, entity: str, component: str, static: bool = False) -> list:
    t = table(rrd, entity, component, static)
    return [] if t is None else t[component].to_pylist()


def entities(rrd: Path) -> dict[str, int]:
    """{entity path: temporal rows} (static-only entities map to 0)."""
    out: dict[str, int] = {}
    for line in RrdReader(str(rrd)).store().summary().splitlines():
        path, rows, static = line.split()[:3]
        out.setdefault(path, 0)
        if static == "static=False":
            out[path] += int(rows.removeprefix("rows="))
    return out


def blueprint_views(rrd: Path) -> dict[str, tuple[str, str]]:
    """{view name: (class, origin)} of the blueprint stored in the file."""
    r = RrdReader(str(rrd))
    assert r.blueprints(), "no blueprint in the recording"
    views = {}
    for chunk in r.stream(store=r.blueprints()[0]):
        b = chunk.to_record_batch()
        if "ViewBlueprint:display_name" in b.schema.names:
            for name, cls, origin in zip(b.column("ViewBlueprint:display_name").to_pylist(),
                                         b.column("ViewBlueprint:class_identifier").to_pylist(),
                                         b.column("ViewBlueprint:space_origin").to_pylist()):
                views[name[0]] = (cls[0], origin[0])
    return views


def texts(rrd: Path) -> list[str]:
    return [t[0] for t in values(rrd, bp.EVENTS, "TextLog:text")]


def info_text(rrd: Path) -> str:
    return values(rrd, bp.INFO, "TextDocument:text", static=True)[-1][0]


def packed(rgb) -> int:
    r, g, b = rgb
    return (r << 24) | (g << 16) | (b << 8) | 0xFF


def viz(*argv, capsys=None) -> tuple[int, str, str]:
    rc = cli.main(["viz", *map(str, argv)])
    out = capsys.readouterr() if capsys is not None else None
    return rc, (out.out if out else ""), (out.err if out else "")


# ----------------------------------------------------------------------------------------------------------------
# Datasets
# ----------------------------------------------------------------------------------------------------------------
def write_dataset(root: Path, task: str, seeds: list[int], *, sim_state=False, cameras=False, weights=None,
                  drop: tuple[str, ...] = (), sidecar: dict | None = None, max_steps: int | None = None) -> Path:
    """A dataset following the contract, from real scripted episodes (play_episode), written with LeRobotDataset.

    ``cameras`` adds 24x24 ``observation.images.{top,side}`` (PNG frames); ``drop`` leaves features out (to test
    the viewer's errors). ``weights`` defaults to "gating" for chains. ``max_steps`` cuts episodes short (the
    viewer does not care whether an episode succeeded).
    """
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_roman.env import make_env
    from lerobot_roman.env.oracle import play_episode

    tspec = spec.resolve_task(task)
    gating = (len(tspec.chain) > 1) if weights is None else weights
    env = make_env(task, obs_type="pixels_state" if cameras else "state", image_size=(24, 24),
                   disable_env_checker=True, **({"max_episode_steps": max_steps} if max_steps else {}))
    feats = {
        spec.OBS_STATE_KEY: {"dtype": "float32", "shape": (9,), "names": list(spec.PROPRIO_NAMES)},
        spec.OBS_ENV_STATE_KEY: {"dtype": "float32", "shape": (29,), "names": list(spec.EXTERO_NAMES)},
        spec.ACTION_KEY: {"dtype": "float32", "shape": (4,), "names": list(spec.ACTION_NAMES)},
        "next.reward": {"dtype": "float32", "shape": (1,), "names": None},
        "next.done": {"dtype": "bool", "shape": (1,), "names": None},
        "next.success": {"dtype": "bool", "shape": (1,), "names": None},
    }
    if gating:
        feats[spec.EXPERT_WEIGHTS_KEY] = {"dtype": "float32", "shape": (7,), "names": list(spec.EXPERT_WEIGHT_NAMES)}
    if sim_state:
        feats[spec.SIM_STATE_KEY] = {"dtype": "float32", "shape": (env.unwrapped.sim_state_size,), "names": None}
    if cameras:
        for cam in ("top", "side"):
            feats[f"observation.images.{cam}"] = {"dtype": "image", "shape": (24, 24, 3),
                                                 "names": ["height", "width", "channels"]}
    feats = {k: v for k, v in feats.items() if k not in drop}
    ds = LeRobotDataset.create(f"local/{root.name}", fps=10, root=root, features=feats, robot_type="roman_panda",
                               use_videos=False)
    lab = env.unwrapped
    for seed in seeds:
        states = []
        orig_step = lab.step

        def step(action, _orig=orig_step, _states=states):
            _states.append(lab.get_sim_state().astype(np.float32))
            return _orig(action)

        lab.step = step
        frames = []

        def on_step(obs, action, executed, w, reward, terminated, truncated, info, _frames=frames):
            f = {spec.OBS_STATE_KEY: obs["agent_pos"], spec.OBS_ENV_STATE_KEY: obs["environment_state"],
                 spec.ACTION_KEY: np.asarray(action, np.float32),
                 "next.reward": np.array([reward], np.float32), "next.done": np.array([terminated or truncated]),
                 "next.success": np.array([info["is_success"]]), spec.EXPERT_WEIGHTS_KEY: np.asarray(w, np.float32),
                 "task": tspec.description}
            if cameras:
                for cam in ("top", "side"):
                    f[f"observation.images.{cam}"] = obs["pixels"][cam]
            _frames.append(f)

        play_episode(env, seed, on_step=on_step)
        del lab.step
        for f, s in zip(frames, states):
            if sim_state:
                f[spec.SIM_STATE_KEY] = s
            ds.add_frame({k: v for k, v in f.items() if k in feats or k == "task"})
        ds.save_episode()
    ds.finalize()
    env.close()
    meta = {"kind": "gating" if gating else "skill", "skill": None if gating else task,
            "scenarios": [task] if gating else [], "noise_cm": 0.0, "generator": "tests/test_viz.py",
            "command": "write_dataset", **(sidecar or {})}
    (root / spec.ROMAN_META_FILE).write_text(json.dumps(meta))
    return root


@pytest.fixture(scope="module")
def data(tmp_path_factory) -> dict[str, Path]:
    base = tmp_path_factory.mktemp("viz_data")
    try:
        from lerobot_roman.datasets import generate
    except ImportError:  # the generator is optional for these tests
        generate = None
    # an S2 gating episode (two experts, one switch) with sim_state, recorded with seed 5
    if generate is not None and hasattr(generate, "generate_gating_dataset"):
        generate.generate_gating_dataset(["S2"], 1, base / "gating", sim_state=True, progress=False, seed=5,
                                         workers=1)
    else:
        write_dataset(base / "gating", "S2", [5], sim_state=True, sidecar={"episode_seeds": [5]})
    # a skill dataset with cameras, no sim_state, and a seed the viewer cannot find (no episode_seeds in the
    # sidecar, none below 1000), cut short to keep the test fast
    write_dataset(base / "cams", "push_button", [1000], cameras=True, max_steps=15)
    return {"gating": base / "gating", "cams": base / "cams", "base": base}


def episode_length(root: Path, episode: int) -> int:
    import pandas as pd

    eps = pd.concat(pd.read_parquet(p) for p in sorted((root / "meta" / "episodes").rglob("*.parquet")))
    return int(eps.loc[eps["episode_index"] == episode, "length"].iloc[0])


def dataset_column(root: Path, episode: int, key: str) -> np.ndarray:
    import pandas as pd

    df = pd.concat(pd.read_parquet(p) for p in sorted((root / "data").rglob("*.parquet")))
    df = df[df["episode_index"] == episode].sort_values("frame_index")
    return np.stack(df[key].to_numpy())


# ----------------------------------------------------------------------------------------------------------------
# Replays
# ----------------------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def exact_rrd(data, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("viz_out") / "gating_ep0.rrd"
    assert cli.main(["viz", "--root", str(data["gating"]), "--episode", "0", "--rrd", str(out)]) == 0
    return out


def test_replay_entities_rows_weights_colours_blueprint(data, exact_rrd):
    T = episode_length(data["gating"], 0)
    ents = entities(exact_rrd)
    for body in MOVING_BODIES:
        assert ents[f"/lab/bodies/{body}"] == T, body
    assert "/lab/bodies/world/boxes" in ents and "/lab/bodies/panda0_link7/mesh_0" in ents
    for skill in spec.SKILLS:
        assert ents[bp.weight_path(skill)] == T
    for path in (bp.EE_TCP, bp.EE_TRAIL, bp.GRIPPER_CLOSED, bp.FINGER_FORCE, bp.OBSERVED_POINTS,
                 bp.action_path("gripper_cmd", "recorded")):
        assert ents[path] == T, path
    assert bp.EE_PATH in ents and bp.INFO in ents and ents[bp.EVENTS] > 0
    # every entity stays out of LeRobot's namespaces
    assert all(p.split("/")[1] in ("lab", "ee", "weights", "cameras", "__properties") for p in ents)

    frames = table(exact_rrd, bp.weight_path("push"), "Scalars:scalars")[bp.TIMELINE_FRAME].to_pylist()
    assert frames == list(range(T))
    times = table(exact_rrd, bp.weight_path("push"), "Scalars:scalars")[bp.TIMELINE_TIME].cast(pa.int64()).to_numpy()
    np.testing.assert_allclose(times / 1e9, np.arange(T) / 10, atol=1e-6)  # duration timeline, seconds

    w = np.array([[v[0] for v in values(exact_rrd, bp.weight_path(s), "Scalars:scalars")] for s in spec.SKILLS]).T
    assert w.shape == (T, 7)
    np.testing.assert_allclose(w.sum(axis=1), 1.0, atol=1e-6)
    np.testing.assert_allclose(w, dataset_column(data["gating"], 0, spec.EXPERT_WEIGHTS_KEY), atol=1e-7)
    active = {spec.SKILLS[i] for i in np.argmax(w, axis=1)}
    assert active == {"push", "push_button"}

    for skill in spec.SKILLS:
        assert values(exact_rrd, bp.weight_path(skill), "SeriesLines:names", static=True) == [[skill]]
        assert values(exact_rrd, bp.weight_path(skill), "SeriesLines:colors", static=True) == \
            [[packed(spec.SKILL_COLORS[skill])]]
    # the tool-centre point takes the active expert's colour
    colours = [c[0] for c in values(exact_rrd, bp.EE_TCP, "Points3D:colors")]
    assert colours[0] == packed(spec.SKILL_COLORS["push"]) and colours[-1] == packed(spec.SKILL_COLORS["push_button"])

    views = blueprint_views(exact_rrd)
    assert views["expert weights (gating network)"] == ("TimeSeries", bp.WEIGHTS)
    assert views["lab (3D)"][0] == "3D"
    assert views["events"] == ("TextLog", bp.EVENTS)
    assert views["about this recording"] == ("TextDocument", bp.INFO)


def test_replay_exact_poses_and_events(data, exact_rrd):
    from lerobot_roman.env.lab_env import RomanLabEnv

    assert "exact" in info_text(exact_rrd) and "reconstructed" not in info_text(exact_rrd)
    sim = dataset_column(data["gating"], 0, spec.SIM_STATE_KEY)
    lab = RomanLabEnv(task="S2")
    lab.reset(seed=0)
    link7 = values(exact_rrd, "/lab/bodies/panda0_link7", "Transform3D:translation")
    lid = values(exact_rrd, "/lab/bodies/rack", "Transform3D:translation")
    bid = {n: lab.scene.ids.bodies.get(n) for n in ("rack",)}
    import mujoco

    l7 = mujoco.mj_name2id(lab.model, mujoco.mjtObj.mjOBJ_BODY, "panda0_link7")
    for t in (0, len(sim) // 2, len(sim) - 1):
        lab.set_sim_state(sim[t])
        np.testing.assert_allclose(link7[t][0], lab.data.xpos[l7], atol=1e-5)
        np.testing.assert_allclose(lid[t][0], lab.data.xpos[bid["rack"]], atol=1e-5)
    lab.close()
    # the rack ends on the belt, far from where it started
    assert np.linalg.norm(np.subtract(lid[-1][0], lid[0][0])) > 0.05

    log = texts(exact_rrd)
    assert log[0].startswith("expert -> push ")
    for needle in ("expert -> push_button", "stage 1/2 completed: push", "stage 2/2 completed: push_button",
                   "success"):
        assert any(needle in line for line in log), (needle, log)
    i_push = next(i for i, line in enumerate(log) if "completed: push" in line)
    i_button = next(i for i, line in enumerate(log) if "expert -> push_button" in line)
    assert i_push <= i_button + 1  # the push stage completes around the switch to push_button


def test_reconstructed_poses_match_exact_when_the_seed_is_known(data, exact_rrd, tmp_path, capsys):
    out = tmp_path / "recon.rrd"
    rc, stdout, _ = viz("--root", data["gating"], "--rrd", out, "--poses", "actions", "--seed-search", 3,
                        capsys=capsys)
    assert rc == 0
    assert "reconstructed, approximate" in stdout and "reconstructed" in info_text(out)
    assert "seed 5, whose first observation matches" in info_text(out)  # from the sidecar's episode_seeds
    for body in ("panda0_link7", "rack", "button"):
        a = np.array([v[0] for v in values(out, f"/lab/bodies/{body}", "Transform3D:translation")])
        b = np.array([v[0] for v in values(exact_rrd, f"/lab/bodies/{body}", "Transform3D:translation")])
        assert a.shape == b.shape
        np.testing.assert_allclose(a, b, atol=2e-3)  # same seed + same actions + deterministic physics


def test_reconstruction_without_a_matching_seed_says_so(data, tmp_path, capsys):
    out = tmp_path / "cams.rrd"
    rc, stdout, _ = viz("--root", data["cams"], "--rrd", out, "--seed-search", 3, capsys=capsys)
    assert rc == 0
    assert "none matched" in stdout and "reconstructed, approximate" in stdout
    assert "deviates from the recorded one by up to" in stdout
    doc = info_text(out)
    assert "Poses are reconstructed, approximate" in doc and "hand moved to the recorded start" in doc
    assert "one-hot" in doc
    T = episode_length(data["cams"], 0)
    ents = entities(out)
    # a skill dataset: one-hot weights for its skill, every frame
    w = np.array([[v[0] for v in values(out, bp.weight_path(s), "Scalars:scalars")] for s in spec.SKILLS]).T
    assert w.shape == (T, 7) and np.all(w[:, spec.SKILLS.index("push_button")] == 1.0)
    np.testing.assert_allclose(w.sum(axis=1), 1.0)
    # camera frames
    for cam in ("top", "side"):
        assert ents[bp.camera_path(cam)] == T
    views = blueprint_views(out)
    assert views["top"] == ("2D", "/cameras/top") and views["side"] == ("2D", "/cameras/side")
    # the recorded tool-centre point is what /ee shows, whatever the reconstruction did
    tcp = np.array([v[0] for v in values(out, bp.EE_TCP, "Points3D:positions")])
    np.testing.assert_allclose(tcp, dataset_column(data["cams"], 0, spec.OBS_STATE_KEY)[:, :3], atol=1e-6)


# ----------------------------------------------------------------------------------------------------------------
# Bad input: exit code 2 and a message naming the problem
# ----------------------------------------------------------------------------------------------------------------
def test_bad_inputs(data, tmp_path, capsys, monkeypatch):
    rc, _, err = viz("--root", data["gating"], "--episode", 7, "--rrd", tmp_path / "x.rrd", capsys=capsys)
    assert rc == 2 and "episode 7 is not in dataset" in err and "it has 1 episode(s) (episodes 0..0)" in err

    rc, _, err = viz("--root", tmp_path / "nothing", "--rrd", tmp_path / "x.rrd", capsys=capsys)
    assert rc == 2 and "no LeRobotDataset at" in err and "meta/info.json is missing" in err

    blocker = tmp_path / "a_file"
    blocker.write_text("")
    rc, _, err = viz("--root", data["gating"], "--rrd", blocker / "out.rrd", capsys=capsys)
    assert rc == 2 and "cannot write --rrd" in err
    rc, _, err = viz("--root", data["gating"], "--rrd", tmp_path / "out.txt", capsys=capsys)
    assert rc == 2 and "--rrd must name an .rrd file" in err

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    rc, _, err = viz("--root", data["gating"], "--rrd", tmp_path / "x.rrd", "--spawn", capsys=capsys)
    assert rc == 2 and "--spawn needs a display" in err and "--serve-web" in err

    rc, _, err = viz("--root", data["cams"], "--rrd", tmp_path / "x.rrd", "--poses", "sim_state", capsys=capsys)
    assert rc == 2 and "sim_state (asked for by --poses sim_state" in err

    rc, _, err = viz("--root", data["cams"], "--rrd", tmp_path / "x.rrd", "--screenshot", tmp_path / "x.jpg",
                     capsys=capsys)
    assert rc == 2 and "--screenshot must name a .png file" in err
    monkeypatch.setenv("RERUN_CLI_PATH", "/bin/false")  # a "viewer" that exits at once
    rc, _, err = viz("--root", data["cams"], "--rrd", tmp_path / "y.rrd", "--screenshot", tmp_path / "y.png",
                     capsys=capsys)
    assert rc == 2 and "the headless Rerun viewer did not start" in err and "mesa-vulkan-drivers" in err


def test_dataset_without_the_needed_features(tmp_path, capsys):
    root = write_dataset(tmp_path / "no_action", "push_button", [0], drop=(spec.ACTION_KEY,), max_steps=5)
    rc, _, err = viz("--root", root, "--rrd", tmp_path / "x.rrd", capsys=capsys)
    assert rc == 2 and "lacks the features" in err and "action (float32 (4,)" in err and "sim_state" in err

    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    other = tmp_path / "other_robot"
    ds = LeRobotDataset.create("local/other_robot", fps=10, root=other, use_videos=False, features={
        "observation.state": {"dtype": "float32", "shape": (6,), "names": [f"j{i}" for i in range(6)]},
        "action": {"dtype": "float32", "shape": (6,), "names": [f"j{i}" for i in range(6)]}})
    for _ in range(3):
        ds.add_frame({"observation.state": np.zeros(6, np.float32), "action": np.zeros(6, np.float32), "task": "x"})
    ds.save_episode()
    ds.finalize()
    rc, _, err = viz("--root", other, "--rrd", tmp_path / "x.rrd", capsys=capsys)
    assert rc == 2 and "observation.state with shape (9,) (it has (6,))" in err and "action (float32 (4,)" in err


# ----------------------------------------------------------------------------------------------------------------
# Rollouts
# ----------------------------------------------------------------------------------------------------------------
def test_rollout_scripted(tmp_path, capsys):
    out = tmp_path / "scripted.rrd"
    rc = cli.main(["rollout", "--scripted", "--task", "push_button", "--episodes", "1", "--seed", "2",
                   "--rrd", str(out)])
    stdout = capsys.readouterr().out
    assert rc == 0 and "1/1 episodes successful" in stdout
    steps = int(stdout.split("success after ")[1].split()[0])
    ents = entities(out)
    assert ents["/lab/bodies/panda0_link7"] == steps and ents[bp.weight_path("push_button")] == steps
    assert ents[bp.action_path("ee_vel_cmd.x", "scripted")] == steps
    w = np.array([[v[0] for v in values(out, bp.weight_path(s), "Scalars:scalars")] for s in spec.SKILLS]).T
    assert np.all(w[:, spec.SKILLS.index("push_button")] == 1.0) and np.all(w.sum(axis=1) == 1.0)
    log = texts(out)
    assert log[0] == "episode 0 (seed 2) starts" and "stage 1/1 completed: push_button" in log
    assert log[-1] == f"episode 0 ends: success after {steps} steps"
    assert table(out, "/lab/bodies/panda0_link7", "Transform3D:translation")[bp.TIMELINE_EPISODE].to_pylist() == \
        [0] * steps
    assert "1/1 successful" in info_text(out)


@pytest.fixture(scope="module")
def tiny_checkpoint(tmp_path_factory) -> Path:
    """A randomly initialised roman_moe policy saved like lerobot-train saves it (weights + processors)."""
    from lerobot.configs.types import FeatureType, PolicyFeature

    from lerobot_roman.policies.roman_moe import RomanMoeConfig, RomanMoePolicy, make_roman_moe_pre_post_processors

    torch.manual_seed(0)
    cfg = RomanMoeConfig(
        device="cpu",
        input_features={spec.OBS_STATE_KEY: PolicyFeature(FeatureType.STATE, (9,)),
                        spec.OBS_ENV_STATE_KEY: PolicyFeature(FeatureType.ENV, (29,))},
        output_features={spec.ACTION_KEY: PolicyFeature(FeatureType.ACTION, (4,))},
        expert_hidden_dims=(32, 32), gating_hidden_dims=(16, 16),
    )
    path = tmp_path_factory.mktemp("ckpt") / "pretrained_model"
    RomanMoePolicy(cfg).save_pretrained(path)
    pre, post = make_roman_moe_pre_post_processors(cfg)
    pre.save_pretrained(path)
    post.save_pretrained(path)
    return path


def test_rollout_policy_logs_weights_and_expert_actions(tiny_checkpoint, tmp_path, capsys):
    out = tmp_path / "policy.rrd"
    rc = cli.main(["rollout", f"--policy.path={tiny_checkpoint}", "--task", "S2", "--episodes", "2",
                   "--max-steps", "12", "--rrd", str(out)])
    stdout = capsys.readouterr().out
    assert rc == 0 and "time limit after 12 steps" in stdout
    n = 24  # two episodes of 12 steps, one after the other on the frame_index timeline
    ents = entities(out)
    assert ents["/lab/bodies/panda0_link7"] == n
    w = np.array([[v[0] for v in values(out, bp.weight_path(s), "Scalars:scalars")] for s in spec.SKILLS]).T
    assert w.shape == (n, 7) and np.all(w >= 0)
    np.testing.assert_allclose(w.sum(axis=1), 1.0, atol=1e-5)
    assert not np.allclose(w, np.eye(7)[np.argmax(w, axis=1)])  # a random gating network blends
    for i, axis in enumerate(spec.ACTION_NAMES):
        experts = np.array(values(out, bp.action_path(axis, bp.EXPERTS_SOURCE), "Scalars:scalars"))
        blended = np.array([v[0] for v in values(out, bp.action_path(axis, "blended"), "Scalars:scalars")])
        assert experts.shape == (n, 7) and blended.shape == (n,)
        if i < 3:  # velocity = weighted sum of the experts' proposals (the gripper has its own rule)
            np.testing.assert_allclose(blended, (w * experts).sum(axis=1), atol=1e-5)
    names = values(out, bp.action_path("ee_vel_cmd.x", bp.EXPERTS_SOURCE), "SeriesLines:names", static=True)
    assert names == [list(spec.SKILLS)]
    episodes = table(out, bp.weight_path("push"), "Scalars:scalars")[bp.TIMELINE_EPISODE].to_pylist()
    assert episodes == [0] * 12 + [1] * 12
    assert [t for t in texts(out) if "ends" in t] == ["episode 0 ends: time limit after 12 steps",
                                                     "episode 1 ends: time limit after 12 steps"]
    views = blueprint_views(out)
    assert views["action ee_vel_cmd.x"] == ("TimeSeries", "/ee/action/ee_vel_cmd.x")


def test_rollout_bad_inputs(tmp_path, capsys):
    rc = cli.main(["rollout", "--policy.path", str(tmp_path / "missing"), "--rrd", str(tmp_path / "x.rrd")])
    assert rc == 2
    empty = tmp_path / "empty"
    empty.mkdir()
    rc = cli.main(["rollout", "--policy.path", str(empty), "--rrd", str(tmp_path / "x.rrd")])
    err = capsys.readouterr().err
    assert rc == 2 and "config.json is missing" in err
    rc = cli.main(["rollout", "--scripted", "--episodes", "0", "--rrd", str(tmp_path / "x.rrd")])
    assert rc == 2 and "--episodes must be >= 1" in capsys.readouterr().err
    rc = cli.main(["rollout", "--scripted", "--task", "S9", "--rrd", str(tmp_path / "x.rrd")])
    assert rc == 2 and "unknown task 'S9'" in capsys.readouterr().err
    rc = cli.main(["rollout", "--scripted", "--sample-gating", "--rrd", str(tmp_path / "x.rrd")])
    assert rc == 2 and "--sample-gating needs --sample-actions" in capsys.readouterr().err
    assert not (tmp_path / "x.rrd").exists()


def test_a_sampled_rollout_draws_the_same_actions_from_the_same_seed(tiny_checkpoint, tmp_path, capsys):
    runs = []
    for name in ("a", "b", "means"):
        out = tmp_path / f"{name}.rrd"
        flags = [] if name == "means" else ["--sample-actions"]
        assert cli.main(["rollout", f"--policy.path={tiny_checkpoint}", "--task", "push_button", "--max-steps", "6",
                         "--seed", "3", *flags, "--rrd", str(out)]) == 0
        assert ("experts sampled" in capsys.readouterr().out) == bool(flags)
        runs.append(np.array(values(out, bp.action_path("ee_vel_cmd.x", "blended"), "Scalars:scalars")))
    np.testing.assert_array_equal(runs[0], runs[1])  # (each episode's draws follow from its seed)
    assert not np.array_equal(runs[0], runs[2])


# ----------------------------------------------------------------------------------------------------------------
# Live logging from another loop, beside LeRobot's own entities
# ----------------------------------------------------------------------------------------------------------------
def test_log_lab_frame_beside_lerobot_entities(tmp_path):
    from lerobot.utils.rerun_visualization import log_rerun_data

    from lerobot_roman.env import make_env
    from lerobot_roman.viz import log_lab_frame

    out = tmp_path / "live.rrd"
    env = make_env("push_button")
    obs, _ = env.reset(seed=0)
    if rr.get_global_data_recording() is None:
        assert log_lab_frame(env) is None  # no recording yet: a no-op, like rr.log
    # the global recording, as lerobot-record --display_data=true would have it (restored afterwards)
    rec = rr.RecordingStream("lerobot_roman_live_test", recording_id="live")
    rec.save(str(out))
    previous = rr.set_global_data_recording(rec)
    lerobot_bp = getattr(log_rerun_data, "blueprint", None)
    try:
        w = np.eye(7)[spec.SKILLS.index("push_button")]
        for t in range(3):
            rr.set_time("step", sequence=t)
            log_lab_frame(env, w)
            log_rerun_data(observation={"ee_pos.x.pos": float(obs["agent_pos"][0])}, action={"gripper_cmd.pos": 1.0})
            obs, *_ = env.step(np.zeros(4, np.float32))
        with pytest.raises(ValueError, match="weights must hold 7 values"):
            log_lab_frame(env, [0.5, 0.5])
        claimed = getattr(log_rerun_data, "blueprint", None)
    finally:
        rec.disconnect()
        rr.set_global_data_recording(previous or rr.RecordingStream("disabled", default_enabled=False))
        log_rerun_data.blueprint = lerobot_bp  # LeRobot's send-once flag, as it was
        env.close()
    assert lerobot_bp is not None or claimed is not None  # our layout took LeRobot's place
    r = RrdReader(str(out))
    assert len(r.blueprints()) == 1  # ours only: LeRobot did not send its grid over it
    views = blueprint_views(out)
    assert views["lab (3D)"][0] == "3D" and views["LeRobot observation / action"] == ("TimeSeries", "/")
    ents = entities(out)
    assert ents["/lab/bodies/panda0_link7"] == 3 and ents[bp.weight_path("push_button")] == 3
    assert ents["/observation.ee_pos.x.pos"] == 3 and ents["/action.gripper_cmd.pos"] == 3
    assert "/lab/bodies/world/boxes" in ents  # static geometry, logged on the first call


def test_geometry_is_small_and_complete():
    geo = LabGeometry()
    names = {s.name for s in geo.bodies}
    assert set(MOVING_BODIES) <= names and "world" in names
    assert 1000 < geo.n_faces < 5000  # the Panda's collision meshes, not its 150k-face visual meshes
    assert {s.name for s in geo.moving} >= set(MOVING_BODIES) and "world" not in {s.name for s in geo.moving}


def test_import_is_cheap():
    code = ("import sys, lerobot_roman.viz, lerobot_roman.viz.blueprint, lerobot_roman.viz.replay, "
            "lerobot_roman.viz.rollout, lerobot_roman.viz.scene3d; "
            "heavy = [m for m in ('rerun', 'mujoco', 'torch', 'lerobot') if m in sys.modules]; "
            "assert not heavy, heavy")
    subprocess.run([sys.executable, "-c", code], check=True)


# ----------------------------------------------------------------------------------------------------------------
# Screenshot (headless viewer; skipped where it cannot start)
# ----------------------------------------------------------------------------------------------------------------
def test_headless_screenshot_shows_the_weights(data, tmp_path, capsys, monkeypatch):
    from PIL import Image

    from lerobot_roman.viz import output

    try:
        output.rerun_executable()
    except ValueError as e:
        pytest.skip(str(e))
    png = tmp_path / "shot.png"
    monkeypatch.setattr(output, "NOTIFICATION_S", 0.0)  # start-up toasts in the picture do not matter here
    rc, _, err = viz("--root", data["gating"], "--episode", 0, "--rrd", tmp_path / "shot.rrd", "--screenshot", png,
                     capsys=capsys)
    if rc == 2 and "headless Rerun viewer" in err:
        pytest.skip(f"the headless Rerun viewer cannot run here: {err.strip()}")
    assert rc == 0, err
    img = np.asarray(Image.open(png).convert("RGB")).astype(int)
    assert img.shape[0] >= 600 and img.shape[1] >= 1000
    assert img.std() > 20  # not blank
    h, w, _ = img.shape
    right = img[:, w // 2 :]  # the weights plot is in the right half
    for skill in ("push", "push_button"):
        close = np.abs(right - np.array(spec.SKILL_COLORS[skill])).max(axis=2) <= 12
        assert close.sum() > 200, f"{skill}'s series colour is missing from the screenshot"
