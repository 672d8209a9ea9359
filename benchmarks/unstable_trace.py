"""Trace one episode that ended "unstable": the last decisions, the fastest degree of freedom and its joint.

    python benchmarks/unstable_trace.py OUT/bc/moe/gating/checkpoints/last/pretrained_model S6 100009

It showed that bc_v3's "unstable" ends are a vial falling off the table (no floor) until its speed trips the
instability check (docs/bc.md, "The hand-over").
"""
import sys, numpy as np, torch
torch.set_num_threads(1)
import lerobot_roman; lerobot_roman.register_lerobot_types()
from lerobot_roman.env import make_env
from lerobot_roman.training.bc import obs_batch
from lerobot_roman.policies.roman_moe.modeling_roman_moe import RomanMoePolicy
ckpt, task, seed = sys.argv[1], sys.argv[2], int(sys.argv[3])
pol = RomanMoePolicy.from_pretrained(ckpt); pol.config.mode = "blend"; pol.eval()
env = make_env(task, noise_cm=0.5, disable_env_checker=True); lab = env.unwrapped
obs, _ = env.reset(seed=seed)
m, d = lab.model, lab.data
hist = []
for t in range(3000):
    with torch.inference_mode():
        a = pol.select_action(obs_batch(obs))[0].numpy()
    hist.append((t, np.round(lab.scene.tcp(), 3), np.round(a, 2), float(np.max(np.abs(d.qvel))), int(np.argmax(np.abs(d.qvel))), d.ncon))
    obs, r, te, tr, info = env.step(a)
    if te or tr:
        break
print("end", t, info["is_success"], info["physics_unstable"], info["stages"])
for h in hist[-6:]:
    j = [m.joint(i).name for i in range(m.njnt) if m.jnt_dofadr[i] <= h[4] < m.jnt_dofadr[i] + (6 if m.jnt_type[i] == 0 else 3 if m.jnt_type[i] == 1 else 1)]
    print(h, j)
print("warnings", [(i, d.warning[i].number) for i in range(len(d.warning)) if d.warning[i].number])
