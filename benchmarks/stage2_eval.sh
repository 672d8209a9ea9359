#!/usr/bin/env bash
# Evaluate benchmarks/stage2.py's runs as they finish, into the bc_table.py layout (resumable: done cells are
# skipped). Each expert alone at N=200 twice: deterministic means, and sampled from its learnt Gaussian
# (--sample-actions, as ML-Agents' inference and stage 2's training act); then S1..S7 at N=100, sampled, on the
# final checkpoint (two processes). Each expert's cells use its own run's final checkpoint (its weights there are
# the final ones). Usage:  bash benchmarks/stage2_eval.sh STAGE2_DIR TABLE_DIR
set -euo pipefail
run=$1 table=$2
py=${PYTHON:-.venv/bin/python}
skills=(push_button pick_place pick_drop rotate_open pull_open push pick_insert)
for i in "${!skills[@]}"; do
  s=${skills[$i]} ck=$run/${i}_${skills[$i]}/checkpoints/last/pretrained_model
  while [ ! -f "$run/${i}_$s/summary.json" ]; do sleep 20; done
  $py benchmarks/bc_table.py eval --policy.path "$ck" --label "ours: ROMAN experts (stage 2, sampled)" \
      --out "$table" --episodes 200 --tasks "$s" --sample-actions
  $py benchmarks/bc_table.py eval --policy.path "$ck" --label "ours: ROMAN experts (stage 2, mean)" \
      --out "$table" --episodes 200 --tasks "$s"
done
final=$run/6_pick_insert/checkpoints/last/pretrained_model
label="ours: ROMAN (stage-2 experts + BC MN, sampled)"
$py benchmarks/bc_table.py eval --policy.path "$final" --label "$label" --out "$table" --episodes 100 \
    --tasks S7 S4 S2 S1 --sample-actions &
$py benchmarks/bc_table.py eval --policy.path "$final" --label "$label" --out "$table" --episodes 100 \
    --tasks S6 S5 S3 --sample-actions
wait
