"""``lerobot-roman rollout``: run a ``roman_moe`` policy (or the scripted demonstrator) in the lab, live in Rerun.

Usage::

    lerobot-roman rollout --policy.path=CKPT --task S7 --episodes 3 [--noise-cm 0.5] [--seed 0] [--rrd OUT.rrd]
    lerobot-roman rollout --scripted --task S3 --episodes 1 --rrd s3.rrd --screenshot s3.png
    lerobot-roman rollout --policy.path=CKPT --task S7 --serve-web        # watch it in a browser while it runs

``CKPT`` is a ``pretrained_model`` folder written by ``lerobot-train`` (or ``save_pretrained`` plus the saved
processors), or a Hub repo id. The policy runs through its own pre/post processors
(``make_pre_post_processors(policy.config, pretrained_path=CKPT)``), exactly as ``lerobot-eval`` runs it.

Every control step is logged as it happens (one ``rr.log`` per entity; the lab runs at 10 Hz so this costs
nothing): the same 3D lab, tool-centre point, gripper and expert-weight views as ``lerobot-roman viz``, plus the
blended action the env executes (``/ee/action/<axis>/blended``) and each expert's proposal
(``/ee/action/<axis>/experts``: seven series named by skill, from ``policy.last_expert_actions``). Episodes
follow each other on the ``frame_index`` (global step) and ``time`` timelines; the ``episode`` timeline says which
one a step belongs to.
Events: expert switches, completed stages, and how each episode ended.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from lerobot_roman import spec
from lerobot_roman.viz import blueprint as bp
from lerobot_roman.viz.replay import path_segments


# --------------------------------------------------------------------------------------------------------------
# Controllers: a roman_moe checkpoint or the scripted demonstrator, behind one interface
# --------------------------------------------------------------------------------------------------------------
class PolicyController:
    """A ``roman_moe`` checkpoint with its processors: ``act(obs) -> (action (4,), weights (7,)|None,
    expert actions (7, 4)|None)``."""

    source = "blended"

    def __init__(self, path: str, device: str = "cpu", sample_actions: bool = False, sample_gating: bool = False):
        import torch

        torch.set_num_threads(1)
        from lerobot.configs.policies import PreTrainedConfig
        from lerobot.policies.factory import make_pre_post_processors

        from lerobot_roman.policies.roman_moe import RomanMoePolicy

        local = Path(path).expanduser()
        if local.exists():
            cfg_file = local / "config.json"
            if not cfg_file.is_file():
                raise FileNotFoundError(
                    f"no policy checkpoint at {local}: config.json is missing; --policy.path must be the "
                    "pretrained_model folder lerobot-train writes (e.g. outputs/train/RUN/checkpoints/last/"
                    "pretrained_model)"
                )
            kind = json.loads(cfg_file.read_text()).get("type")
            if kind != "roman_moe":
                raise ValueError(f"{local} holds a {kind!r} policy; `lerobot-roman rollout` runs roman_moe policies "
                                 "(use lerobot-eval for other types)")
            missing = [f for f in ("model.safetensors", "policy_preprocessor.json", "policy_postprocessor.json")
                       if not (local / f).is_file()]
            if missing:
                raise FileNotFoundError(
                    f"checkpoint {local} lacks {', '.join(missing)}; save the policy with save_pretrained and its "
                    "pre/post processors with their save_pretrained (lerobot-train writes all of them)"
                )
            path = str(local)
        elif path.startswith(("/", ".", "~")) or path.count("/") != 1:
            raise FileNotFoundError(f"no policy checkpoint folder at {local} (and {path!r} is not a Hub repo id of "
                                    "the form owner/name)")
        try:
            config = PreTrainedConfig.from_pretrained(path)
        except (OSError, ValueError) as e:  # huggingface_hub's errors (not found, offline, ...) derive from these
            raise ValueError(f"could not load the policy config of {path!r} from the Hub: {e}") from None
        if getattr(config, "type", None) != "roman_moe":
            raise ValueError(f"{path} holds a {getattr(config, 'type', None)!r} policy; `lerobot-roman rollout` runs "
                             "roman_moe policies (use lerobot-eval for other types)")
        config.device = device
        self.policy = RomanMoePolicy.from_pretrained(path, config=config)
        self.policy.eval()
        self.pre, self.post = make_pre_post_processors(
            self.policy.config, pretrained_path=path,
            preprocessor_overrides={"device_processor": {"device": device}},
        )
        self.path = path
        self.device = device
        self.has_experts = self.policy.config.variant == "moe"
        c = self.policy.config
        c.sample_actions, c.sample_gating = bool(sample_actions), bool(sample_actions and sample_gating)
        how = ", experts sampled" + (" and gating sampled" if c.sample_gating else "") if c.sample_actions else ""
        self.description = f"roman_moe policy {path} (variant {c.variant}, mode {c.mode}{how})"

    def reset(self, env, seed: int) -> None:
        import torch

        self.policy.reset()
        if self.policy.config.sample_actions:  # (each episode's draws follow from its seed)
            torch.manual_seed(seed)

    def act(self, obs: dict, task: str):
        import torch

        batch = {
            spec.OBS_STATE_KEY: torch.from_numpy(np.asarray(obs["agent_pos"], dtype=np.float32)),
            spec.OBS_ENV_STATE_KEY: torch.from_numpy(np.asarray(obs["environment_state"], dtype=np.float32)),
            "task": task,
        }
        with torch.inference_mode():
            action = self.post(self.policy.select_action(self.pre(batch)))
        action = np.asarray(action.detach().cpu().numpy(), dtype=np.float32).reshape(-1)
        w = self.policy.last_expert_weights
        a = self.policy.last_expert_actions
        weights = None if w is None else w[0].detach().cpu().numpy().astype(np.float64)
        experts = None if a is None else a[0].detach().cpu().numpy().astype(np.float64)
        return action, weights, experts


class ScriptedController:
    """The oracle demonstrator (``lerobot_roman.env.oracle``): one-hot weights, no per-expert proposals."""

    source = "scripted"
    has_experts = False
    description = "the oracle demonstrator (lerobot_roman.env.oracle)"

    def __init__(self):
        self.demo = None
        self.lab = None

    def reset(self, env, seed: int) -> None:
        from lerobot_roman.env.oracle import make_oracle

        self.lab = env.unwrapped
        self.demo = make_oracle(self.lab, np.random.default_rng(seed))

    def act(self, obs: dict, task: str):
        from lerobot_roman.env.oracle import oracle_action

        action, weights = oracle_action(self.demo, self.lab)
        return np.asarray(action, np.float32), np.asarray(weights, np.float64), None


# --------------------------------------------------------------------------------------------------------------
# The rollout loop
# --------------------------------------------------------------------------------------------------------------
def action_sources(controller) -> tuple[str, ...]:
    return (controller.source, bp.EXPERTS_SOURCE) if controller.has_experts else (controller.source,)


def _end_reason(info: dict, terminated: bool, truncated: bool) -> str:
    if info.get("is_success"):
        return "success"
    if info.get("physics_unstable"):
        return "physics unstable"
    if terminated:
        return "the hand left the workspace"
    return "time limit"


def rollout(rec, env, controller, episodes: int, seed: int, cameras: bool = False) -> list[dict]:
    """Run ``episodes`` episodes, logging every step to ``rec``; returns one result dict per episode."""
    import rerun as rr

    from lerobot_roman.viz.scene3d import LabFrameLogger

    lab = env.unwrapped
    logger = LabFrameLogger(lab.model, rec)
    bp.log_series_styles(rec, action_sources=action_sources(controller))
    step = 0
    results = []
    dt = lab.control_dt
    n_pts = len(spec.EXTERO_POINTS)
    rec.log(bp.OBSERVED_POINTS, rr.Points3D.from_fields(radii=0.006, colors=[(255, 230, 80)],
                                                        labels=list(spec.EXTERO_POINTS), show_labels=False),
            static=True)
    for e in range(episodes):
        ep_seed = seed + e
        obs, info = env.reset(seed=ep_seed)
        controller.reset(env, ep_seed)
        logger.reset()
        stages = dict(info["stages"])
        prev_active = None
        path, path_w = [], []
        t0 = step
        while True:
            rec.set_time(bp.TIMELINE_FRAME, sequence=step)
            rec.set_time(bp.TIMELINE_TIME, duration=step * dt)
            rec.set_time(bp.TIMELINE_EPISODE, sequence=e)
            action, weights, experts = controller.act(obs, lab.task_description)
            logger.log(env, weights)
            if step == t0:
                rec.log(bp.EVENTS, rr.TextLog(f"episode {e} (seed {ep_seed}) starts", level="INFO"))
            if weights is not None:
                active = int(np.argmax(weights))
                if active != prev_active:
                    skill = spec.SKILLS[active]
                    rec.log(bp.EVENTS, rr.TextLog(f"expert -> {skill} (weight {weights[active]:.2f})", level="INFO",
                                                  color=bp.SKILL_RGB[skill]))
                    prev_active = active
            for i, axis in enumerate(spec.ACTION_NAMES):
                rec.log(bp.action_path(axis, controller.source), rr.Scalars(float(action[i])))
                if experts is not None:
                    rec.log(bp.action_path(axis, bp.EXPERTS_SOURCE), rr.Scalars(experts[:, i]))
            rec.log(bp.OBSERVED_POINTS, rr.Points3D(
                np.asarray(obs["environment_state"][: 3 * n_pts], np.float32).reshape(n_pts, 3)))
            if cameras and "pixels" in obs:
                for name, img in obs["pixels"].items():
                    rec.log(bp.camera_path(name), rr.Image(img).compress(jpeg_quality=90))
            path.append(lab.scene.tcp().astype(np.float32))
            if weights is not None:
                path_w.append(weights)

            obs, reward, terminated, truncated, info = env.step(action)
            step += 1
            for i, skill in enumerate(lab.chain):
                if info["stages"].get(skill) and not stages.get(skill):
                    rec.log(bp.EVENTS, rr.TextLog(f"stage {i + 1}/{len(lab.chain)} completed: {skill}",
                                                  level="INFO", color=bp.SKILL_RGB[skill]))
            stages = dict(info["stages"])
            if terminated or truncated:
                break
        reason = _end_reason(info, terminated, truncated)
        rec.log(bp.EVENTS, rr.TextLog(f"episode {e} ends: {reason} after {step - t0} steps",
                                      level="INFO" if info.get("is_success") else "WARN"))
        strips, colours = path_segments(np.array(path), np.array(path_w) if len(path_w) == len(path) else None)
        rec.log(bp.EE_PATH, rr.LineStrips3D(strips, colors=colours, radii=bp.PATH_RADIUS))
        done = [s for s in lab.chain if info["stages"].get(s)]
        results.append({"episode": e, "seed": ep_seed, "success": bool(info.get("is_success")), "steps": step - t0,
                        "end": reason, "stages_done": done})
        print(f"episode {e} (seed {ep_seed}): {reason} after {step - t0} steps; stages done: "
              f"{len(done)}/{len(lab.chain)} ({', '.join(done) or '-'})", flush=True)
    return results
