"""The settings of ``lerobot-roman run``: :class:`RunConfig` (everything that determines a run's outputs) and the
:data:`PRESETS` (``default``, ``--quick``)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

from lerobot_roman import spec

DEFAULT_OUT = Path("outputs/roman_run")


@dataclass(frozen=True)
class RunConfig:
    """Everything that determines the outputs of a run (saved as ``OUT/run_config.json``).

    The BC budget comes from measured curves (``docs/bc.md``): the in-process trainer (:mod:`lerobot_roman.training.bc`)
    fits an expert's 10,000 steps in about a minute on one core, and the checkpoint is chosen by selection rollouts
    every ``select_every`` steps (``select_episodes`` episodes; the gating network a fifth of that per scenario). The
    demonstrations are the paper's budget (20 per expert, 6 per scenario) played by the oracle with DART noise
    (``dart_sigma``), at the evaluation's noise level, push's also with DART retreats home (``dart_retreat``).
    ``bc_obs_noise_cm`` > 0 gives every BC batch fresh observation noise of that level on top of the recorded one (an
    option, measured per expert at 0 and 0.5 cm: ``docs/bc.md``, "Without observation noise"). 5 evaluation episodes
    per cell keep the job within 20 minutes of an idle 2-core machine; the README's table uses ``lerobot-roman
    eval-table --episodes 100`` on the same checkpoints.

    ``stage2`` (``lerobot-roman run --full``) adds the paper's stage 2 (:mod:`lerobot_roman.rl.hybrid`): each
    expert from its BC network, then the gating network over the stage-2 experts, then the monolithic baseline, each
    run evaluated every rollout of ``stage2_buffer`` env steps (``stage2_eval_episodes`` episodes, the start
    included) and stopped once ``stage2_patience`` evaluations in a row have not beaten the best, at most
    ``stage2_steps`` (``stage2_steps_gating`` for the gating and monolithic networks) env steps; each hands on its
    best-evaluated checkpoint. ``stage2_ablation`` trains every network of the hierarchy with one of the paper's
    Table 2c switches.
    """

    demos_per_skill: int = 20  # the paper's N = 20 per expert
    demos_per_scenario: int = 6  # the paper's N = 42 for the MN: 6 per scenario
    demo_noise_cm: float = 0.5  # the demonstrations see the same observation noise as the evaluation
    dart_sigma: float = 0.3  # DART perturbation of the executed velocity (0: plain demonstrations)
    # DART retreats home: the chance per decision, one for every dataset or per dataset ("push=0.03"; the others
    # none). push's, measured: 0.91 alone with none, 0.99 at 0.03 (docs/bc.md, "DART retreats").
    dart_retreat: float | str = "push=0.03"
    steps_expert: int = 10_000
    steps_gating: int = 10_000
    steps_monolithic: int = 20_000
    batch_size: int = 256
    bc_obs_noise_cm: float = 0.0  # fresh observation noise on every BC batch (docs/bc.md, "Without observation noise")
    select_every: int = 1_000
    select_episodes: int = 10
    eval_episodes: int = 5
    eval_noise_cm: float = 0.5  # the paper's main setting (its noise model: sigma = L/3, clipped at +-L)
    monolithic: bool = True
    seed: int = 0  # demonstrations use seeds seed, seed + 1, ...; training uses 1000 + seed
    eval_seed: int = spec.EVAL_SEED  # evaluation episode i uses eval_seed + i (never a demonstration or selection seed)
    stage2: bool = False
    stage2_steps: int = 102_400
    stage2_steps_gating: int = 102_400
    stage2_buffer: int = 10_240  # the original configs' PPO buffer
    stage2_eval_episodes: int = 20
    stage2_patience: int = 2
    stage2_ablation: str = "full"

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
                        eval_noise_cm=self.eval_noise_cm, obs_noise_cm=self.bc_obs_noise_cm, seed=1000 + self.seed)

    def hybrid_config(self, network: str, workers: int):
        """The stage-2 :class:`~lerobot_roman.rl.hybrid.HybridConfig` of ``network`` (a skill, ``gating`` or
        ``monolithic``): the paper's method and the original configs, this run's budget, evaluation and stopping
        rule. ``workers`` processes step ``4 * workers`` envs (stepping a group of envs per message keeps the cores
        busier than one env per process: ``docs/stage2.md``, "Throughput"). Its minibatch is the original 1024 or
        the whole buffer, whichever is smaller. Every network acts by its mean, in training's evaluations (the
        frozen experts under the gating network too) and in the table, as the BC networks do: on push's stage-2
        checkpoint the means succeeded in 183 of 200 episodes, its samples in 179 (``docs/stage2.md``)."""
        from lerobot_roman.rl.hybrid import HybridConfig

        steps = self.stage2_steps if network in spec.SKILLS else self.stage2_steps_gating
        n_envs = 4 * workers
        buffer = self.stage2_buffer - self.stage2_buffer % n_envs
        return HybridConfig(target=network, steps=steps, ablation=self.stage2_ablation, buffer=buffer,
                            minibatch=min(1024, buffer), n_envs=n_envs, env_workers=workers,
                            noise_cm=self.eval_noise_cm,
                            checkpoint_every=1, eval_episodes=self.stage2_eval_episodes,
                            patience=self.stage2_patience, expert_actions="mean", seed=2000 + self.seed)


PRESETS: dict[str, RunConfig] = {
    "default": RunConfig(),
    # A first look: every stage runs, on little data and few steps (the policies are barely trained).
    "quick": RunConfig(demos_per_skill=3, demos_per_scenario=1, steps_expert=50, steps_gating=50,
                       steps_monolithic=50, select_every=50, select_episodes=1, eval_episodes=1, monolithic=False,
                       stage2_steps=256, stage2_steps_gating=256, stage2_buffer=128, stage2_eval_episodes=1,
                       stage2_patience=1),
}
