"""Configuration of the ``roman_moe`` policy: seven skill experts blended by a gating network (the paper's MN)."""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.configs import NormalizationMode, PreTrainedConfig
from lerobot.optim import AdamWConfig
from lerobot.utils.constants import OBS_ENV_STATE, OBS_STATE

from lerobot_roman import spec

VARIANTS = ("moe", "monolithic")
TRAIN_TARGETS = ("auto", *spec.SKILLS, "gating", "monolithic")
MODES = ("blend", *spec.SKILLS)
GATING_SOFTMAX = ("clamp_scaled", "plain")


@PreTrainedConfig.register_subclass("roman_moe")
@dataclass
class RomanMoeConfig(PreTrainedConfig):
    """Configuration of ROMAN's hybrid hierarchical policy (``--policy.type=roman_moe``).

    The policy holds one expert MLP per skill in :data:`lerobot_roman.spec.SKILLS` and one gating MLP (the paper's
    Manipulation Network, MN). Expert *i* sees only the features :data:`spec.SKILL_OBS` ``[skill]``, the gating
    network sees :data:`spec.GATING_OBS`; both are picked by name from the concatenation
    ``observation.state ++ observation.environment_state`` (:data:`spec.OBS_NAMES`). The final action is
    ``sum_i w_i * a_i`` for the velocity and the paper's latched-gripper rule for the gripper (see
    :class:`~lerobot_roman.policies.roman_moe.modeling_roman_moe.RomanMoePolicy`).

    One ``lerobot-train`` run trains ONE network (``train_target``); all the others stay frozen and unchanged. A
    sequence of runs chained with ``init_from`` accumulates the seven experts and then the MN in one checkpoint
    (``lerobot-roman train-bc`` runs that sequence).

    Inputs and outputs:
        - ``observation.state`` (9,) named :data:`spec.PROPRIO_NAMES` and ``observation.environment_state`` (29,)
          named :data:`spec.EXTERO_NAMES` are required inputs (the ``roman_lab`` env's ``agent_pos`` /
          ``environment_state``).
        - ``action`` (4,) = :data:`spec.ACTION_NAMES`, velocities in [-1, 1] and a gripper command latched by the
          env (close if <= -0.9, open if >= +0.9, else hold).
        - Training the gating network also needs the per-frame label ``expert_weights`` (7,) named
          :data:`spec.EXPERT_WEIGHT_NAMES` (written by ``lerobot-roman demos --scenarios ...``). It is not an
          ``observation.*`` key, so LeRobot does not treat it as an input.

    The fields you will most likely change: ``train_target`` (usually left at ``auto``), ``init_from`` (to chain
    runs), ``mode`` (per-expert evaluation) and ``variant`` (the monolithic baseline).

    Args:
        variant: ``"moe"`` (seven experts + gating network, the paper's method) or ``"monolithic"`` (the paper's
            baseline: one expert-sized MLP on the full 38-D observation that outputs the 4-D action directly,
            trained by BC on all skill demonstrations; same plumbing, checkpoints and processors).
        train_target: which network a training run fits. ``"auto"`` (default) infers it from the dataset: the
            gating network if the dataset has the ``expert_weights`` feature, otherwise the skill named by the
            dataset's ``meta/roman.json`` sidecar or, failing that, by its task strings
            (:func:`spec.skill_from_task_string`); ``"monolithic"`` for ``variant="monolithic"``. An explicit
            skill, ``"gating"`` or ``"monolithic"`` is checked against the dataset and the variant, and a
            contradiction raises a ValueError before the first training step. The resolved value is written back
            into this field, so ``config.json`` records what was trained.
        mode: inference mode. ``"blend"`` (default) blends the experts with the gating weights; a skill name runs
            that expert alone (its weight is 1), for per-expert evaluation (the paper's first table). Ignored by
            the monolithic variant.
        init_from: path (or Hub repo id) of an earlier ``roman_moe`` ``pretrained_model`` folder. Every network,
            and its observation-normalisation buffers, is initialised from it; then the ``train_target`` network
            gets fresh normalisation statistics from the training dataset and is the only one trained. It is
            only applied when a new training run builds the policy from a dataset (not when a checkpoint is
            loaded with ``from_pretrained``, ``--policy.path`` or ``--resume``, whose weights already contain
            it). Required to train the gating network (its experts must already be trained).
        expert_hidden_dims: hidden layer widths of each expert (and of the monolithic network). The paper and
            its code use 3x256.
        gating_hidden_dims: hidden layer widths of the gating network. Default 3x64: the MN that produced the
            paper's results (the shipped ML-Agents model) is 3x64, although its YAML config says 256; 64 is also
            four times cheaper per decision. Pass ``[256,256,256]`` to follow the config instead.
        activation: hidden activation of every MLP; only ``"silu"`` (ML-Agents' swish) and ``"relu"`` / ``"tanh"``
            are accepted.
        gating_softmax: how the 7 raw gating outputs become weights. ``"clamp_scaled"`` (the original code):
            ``softmax(clamp(out, 0, 1) * gating_temperature)``, so a raw output of 1 against 0 gives a weight of
            ~e^10/(e^10+6) = 0.9997; ``"plain"``: ``softmax(out * gating_temperature)`` without the clamp.
        gating_temperature: the multiplier applied before the softmax (10.0 in the original code).
        log_std_init: initial value of each network's state-independent Gaussian log-std (one per action
            dimension; 7 for the gating network). Not used by BC (MSE on the mean) nor by ``select_action``
            (deterministic means, unless ``sample_actions``); it exists for the GAIL + PPO stage. 0.0 (sigma = 1) is
            ML-Agents 0.15's initialisation.
        sample_actions: ``select_action`` draws each expert's (or the monolithic network's) action from its
            Gaussian (mean + std * noise, then the usual clamp) instead of taking the mean, as ML-Agents' inference
            did (its exported models sample) and as stage 2 trains. Meant for stage-2 experts, whose std is
            learnt; a BC network's std is the untrained ``log_std_init``. Default False: deterministic means.
        sample_gating: with ``sample_actions``, draw the gating network's 7 raw outputs from its Gaussian too
            (only for a gating network fine-tuned by stage 2; a BC one's std is untrained). Default False.
        finetuned_networks: the networks that stage 2 (``lerobot-roman train-hybrid``) fine-tuned, in order.
            Written by train-hybrid, so a checkpoint (also one pulled from the Hub) records whether it is BC
            only; read by ``eval-table``'s default row label. Leave it empty when you configure a run.
        obs_std_floor: lower bound on the per-feature std used to normalise observations (a feature that is
            constant in the demonstrations, such as a fixed target, would otherwise be divided by ~0). 0.01 = 1 cm
            for positions.
        obs_clip: normalised observations are clipped to [-obs_clip, obs_clip] (ML-Agents' normaliser uses 5).
        optimizer_lr: Adam(W) learning rate of the BC runs.
        optimizer_weight_decay: AdamW weight decay (only the trained network's parameters are in the optimizer,
            so frozen networks are never decayed).
        optimizer_grad_clip_norm: gradient-norm clip of the BC runs.
        normalization_mapping: LeRobot's processor normalisation per feature type. IDENTITY everywhere: the
            observations are normalised INSIDE the model, per network, with buffers saved in
            ``model.safetensors`` (each network keeps the statistics of the dataset it was trained on, which one
            processor-level set of stats per checkpoint cannot express), and actions are already in [-1, 1].
    """

    # Input / output structure.
    n_obs_steps: int = 1
    normalization_mapping: dict[str, NormalizationMode] = field(
        default_factory=lambda: {
            "VISUAL": NormalizationMode.IDENTITY,
            "STATE": NormalizationMode.IDENTITY,
            "ENV": NormalizationMode.IDENTITY,
            "ACTION": NormalizationMode.IDENTITY,
        }
    )

    # What is trained / how it is run.
    variant: str = "moe"
    train_target: str = "auto"
    mode: str = "blend"
    init_from: str | None = None

    # Architecture.
    expert_hidden_dims: tuple[int, ...] = (256, 256, 256)
    gating_hidden_dims: tuple[int, ...] = (64, 64, 64)
    activation: str = "silu"
    gating_softmax: str = "clamp_scaled"
    gating_temperature: float = 10.0
    log_std_init: float = 0.0
    sample_actions: bool = False
    sample_gating: bool = False
    finetuned_networks: tuple[str, ...] = ()

    # Observation normalisation (inside the model).
    obs_std_floor: float = 1e-2
    obs_clip: float = 5.0

    # Training preset.
    optimizer_lr: float = 1e-3
    optimizer_weight_decay: float = 0.0
    optimizer_grad_clip_norm: float = 10.0

    def __post_init__(self):
        super().__post_init__()
        self.expert_hidden_dims = tuple(int(d) for d in self.expert_hidden_dims)
        self.gating_hidden_dims = tuple(int(d) for d in self.gating_hidden_dims)
        self.finetuned_networks = tuple(str(n) for n in self.finetuned_networks)
        bad = [n for n in self.finetuned_networks if n not in TRAIN_TARGETS[1:]]
        if bad:
            raise ValueError(f"--policy.finetuned_networks: {bad} are not networks ({', '.join(TRAIN_TARGETS[1:])}); "
                             f"train-hybrid writes this field, leave it empty")
        checks = (
            ("variant", self.variant, VARIANTS),
            ("train_target", self.train_target, TRAIN_TARGETS),
            ("mode", self.mode, MODES),
            ("gating_softmax", self.gating_softmax, GATING_SOFTMAX),
            ("activation", self.activation, ("silu", "relu", "tanh")),
        )
        for name, value, allowed in checks:
            if value not in allowed:
                raise ValueError(f"--policy.{name}={value!r} is not one of {', '.join(allowed)}")
        if self.variant == "monolithic" and self.train_target not in ("auto", "monolithic"):
            raise ValueError(
                f"--policy.variant=monolithic trains the single monolithic network; "
                f"--policy.train_target={self.train_target!r} needs --policy.variant=moe"
            )
        if self.variant == "moe" and self.train_target == "monolithic":
            raise ValueError("--policy.train_target=monolithic needs --policy.variant=monolithic")
        if not self.expert_hidden_dims or not self.gating_hidden_dims or min(
            self.expert_hidden_dims + self.gating_hidden_dims
        ) < 1:
            raise ValueError("expert_hidden_dims and gating_hidden_dims need at least one positive width each")
        if self.n_obs_steps != 1:
            raise ValueError(f"roman_moe is a memoryless policy: n_obs_steps must be 1, got {self.n_obs_steps}")
        if self.gating_temperature <= 0 or self.obs_std_floor <= 0 or self.obs_clip <= 0:
            raise ValueError("gating_temperature, obs_std_floor and obs_clip must be positive")

    def get_optimizer_preset(self) -> AdamWConfig:
        return AdamWConfig(
            lr=self.optimizer_lr,
            weight_decay=self.optimizer_weight_decay,
            grad_clip_norm=self.optimizer_grad_clip_norm,
        )

    def get_scheduler_preset(self) -> None:
        return None

    def validate_features(self) -> None:
        """Check the input features carry ROMAN's observation layout (shapes from :mod:`lerobot_roman.spec`)."""
        expected = {OBS_STATE: len(spec.PROPRIO_NAMES), OBS_ENV_STATE: len(spec.EXTERO_NAMES)}
        for key, dim in expected.items():
            ft = (self.input_features or {}).get(key)
            if ft is None:
                raise ValueError(
                    f"roman_moe needs the input feature {key!r} of shape ({dim},); the inputs are "
                    f"{sorted(self.input_features or {})}. Datasets from `lerobot-roman demos` and the roman_lab "
                    f"env provide it."
                )
            if tuple(ft.shape) != (dim,):
                raise ValueError(f"roman_moe needs {key!r} of shape ({dim},) (spec layout), got {tuple(ft.shape)}")
        act = self.action_feature
        if act is not None and tuple(act.shape) != (spec.ACTION_DIM,):
            raise ValueError(f"roman_moe outputs a ({spec.ACTION_DIM},) action {spec.ACTION_NAMES}, got {act.shape}")

    @property
    def network_names(self) -> tuple[str, ...]:
        """The networks of this variant, in checkpoint order."""
        return ("monolithic",) if self.variant == "monolithic" else (*spec.SKILLS, "gating")

    @property
    def observation_delta_indices(self) -> None:
        return None

    @property
    def action_delta_indices(self) -> None:
        return None

    @property
    def reward_delta_indices(self) -> None:
        return None
