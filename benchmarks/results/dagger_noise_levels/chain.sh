#!/usr/bin/env bash
# DAgger across noise levels on the release: pick_drop, then pull_open, then push (each from the previous result)
set -euo pipefail
cd /work/main
export MUJOCO_GL=egl
L="0.5 0 1.5 2.5"
.venv/bin/lerobot-roman dagger --policy.path=models/roman_moe_stage2 --target pick_drop --dataset /tmp/rel/dagger_pick_drop/dataset --rounds 2 --episodes 60 --eval-episodes 20 --noise-cm $L --root /tmp/d14/dagger_pick_drop --quiet
.venv/bin/lerobot-roman dagger --policy.path=/tmp/d14/dagger_pick_drop/checkpoints/last/pretrained_model --target pull_open --dataset /tmp/rel/demos/pull_open --rounds 2 --episodes 60 --eval-episodes 20 --noise-cm $L --root /tmp/d14/dagger_pull_open --quiet
.venv/bin/lerobot-roman dagger --policy.path=/tmp/d14/dagger_pull_open/checkpoints/last/pretrained_model --target push --dataset /tmp/rel/demos/push --rounds 2 --episodes 60 --eval-episodes 20 --noise-cm $L --root /tmp/d14/dagger_push --quiet
echo CHAIN DONE
