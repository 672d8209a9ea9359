"""Speed of the roman_moe policy on CPU (one thread): select_action latency, batched throughput, BC steps/s.

    python benchmarks/policy_speed.py [--calls 3000]

Latency is the median over many calls of ``select_action`` for batch 1 under ``torch.inference_mode`` (what
lerobot-eval does), once on the bare policy and once including LeRobot's pre/post-processor pipelines (dict ->
batch -> device -> normalise -> policy -> unnormalise -> cpu). Target: <= 0.3 ms bare. For the MoE it also
prints the fused bank's matmuls alone: at batch 1 they stream every weight once per call, a floor that only
smaller networks lower, so a narrower expert configuration is measured beside the default. Training throughput is one
``forward`` + ``backward`` + AdamW step on a batch of 256 for one expert and for the gating network (the others
frozen), i.e. what each lerobot-train BC run does per step minus data loading.
"""

from __future__ import annotations

import argparse
import time

import torch
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_STATE

from lerobot_roman import spec
from lerobot_roman.policies.roman_moe import RomanMoeConfig, RomanMoePolicy, make_roman_moe_pre_post_processors


def _policy(**kw) -> RomanMoePolicy:
    cfg = RomanMoeConfig(
        device="cpu",
        input_features={OBS_STATE: PolicyFeature(FeatureType.STATE, (9,)),
                        OBS_ENV_STATE: PolicyFeature(FeatureType.ENV, (29,))},
        output_features={ACTION: PolicyFeature(FeatureType.ACTION, (4,))},
        **kw,
    )  # fmt: skip
    return RomanMoePolicy(cfg).eval()


def _obs(n: int) -> dict[str, torch.Tensor]:
    return {OBS_STATE: torch.randn(n, 9), OBS_ENV_STATE: torch.randn(n, 29)}


def _median_s(fn, calls: int, warmup: int = 200) -> float:
    for _ in range(warmup):
        fn()
    ts = []
    for _ in range(calls):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    ts.sort()
    return ts[len(ts) // 2]


def _weight_floor_s(policy: RomanMoePolicy, calls: int) -> tuple[float, float]:
    """The fused bank's batched matmuls alone, batch 1 (no gather, activation or blending): the part of
    ``select_action`` that only fewer or smaller weights can shorten (at batch 1 each layer is a matrix-vector
    product, bound by how fast the weights stream from cache)."""
    bank = policy._fused_bank()
    zs = [torch.zeros(w.shape[0], 1, w.shape[1]) for w in bank.weights]
    pairs = list(zip(zs, bank.weights, bank.biases, strict=True))
    mib = sum(w.numel() * w.element_size() for w in bank.weights) / 2**20
    with torch.inference_mode():
        return _median_s(lambda: [torch.baddbmm(b, z, w) for z, w, b in pairs], calls), mib


def _train_steps_per_s(target: str, batch: int, steps: int) -> float:
    policy = _policy(train_target=target).train()
    policy._freeze_all_but_target()
    opt = torch.optim.AdamW(policy.get_optim_params(), lr=1e-3, weight_decay=0.0)
    b = {**_obs(batch), ACTION: torch.rand(batch, 4) * 2 - 1}
    labels = torch.zeros(batch, spec.N_SKILLS)
    labels[torch.arange(batch), torch.randint(0, spec.N_SKILLS, (batch,))] = 1.0
    b[spec.EXPERT_WEIGHTS_KEY] = labels

    def step():
        loss, _ = policy.forward(b)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(policy.get_optim_params(), 10.0)
        opt.step()

    for _ in range(10):
        step()
    t = time.perf_counter()
    for _ in range(steps):
        step()
    return steps / (time.perf_counter() - t)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=3000)
    parser.add_argument("--train-steps", type=int, default=100)
    args = parser.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    print(f"torch {torch.__version__}, threads={torch.get_num_threads()}, cpu")

    configs = (
        ("moe blend (7 x 3x256 experts + 3x64 MN, the default)", {}),
        ("moe blend (7 x 3x128 experts + 3x64 MN)", {"expert_hidden_dims": (128, 128, 128)}),
        ("monolithic 3x256", {"variant": "monolithic"}),
    )
    for label, kw in configs:
        policy = _policy(**kw)
        pre, post = make_roman_moe_pre_post_processors(policy.config)
        one = _obs(1)
        raw = {k: v[0] for k, v in one.items()}  # unbatched, as an env observation dict
        with torch.inference_mode():
            bare = _median_s(lambda p=policy, o=one: p.select_action(o), args.calls)
            full = _median_s(lambda p=policy, a=pre, b=post, r=raw: b(p.select_action(a(dict(r)))), args.calls // 2)
            many = _obs(256)
            per_batch = _median_s(lambda p=policy, o=many: p.select_action(o), max(50, args.calls // 20), warmup=20)
        print(f"{label}:")
        print(f"  select_action batch 1, bare policy        : {bare * 1e3:.3f} ms (median of {args.calls})")
        print(f"  select_action batch 1, with processors    : {full * 1e3:.3f} ms")
        print(f"  select_action batch 256                   : {per_batch * 1e3:.3f} ms/batch = "
              f"{256 / per_batch:,.0f} obs/s")  # fmt: skip
        if "variant" not in kw:
            floor, mib = _weight_floor_s(policy, args.calls)
            print(f"  of which the bank's matmuls alone         : {floor * 1e3:.3f} ms (streams {mib:.1f} MiB of "
                  f"fp32 weights per call)")

    for target in ("pick_place", "gating"):
        sps = _train_steps_per_s(target, 256, args.train_steps)
        print(f"BC training, target={target:<10s} batch 256: {sps:.1f} steps/s ({sps * 256:,.0f} samples/s)")


if __name__ == "__main__":
    main()
