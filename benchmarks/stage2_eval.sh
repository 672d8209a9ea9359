#!/usr/bin/env bash
# Evaluate benchmarks/stage2.py's runs as they finish (N=200 per expert alone, then S1..S7 at N=100 on the final
# checkpoint, in two processes), into the bc_table.py layout. Usage:
#   bash benchmarks/stage2_eval.sh STAGE2_DIR TABLE_DIR
# Each expert's cell uses its own run's final checkpoint (the expert's weights there are the final ones).
set -euo pipefail
run=$1 table=$2
py=${PYTHON:-.venv/bin/python}
skills=(push_button pick_place pick_drop rotate_open pull_open push pick_insert)
for i in "${!skills[@]}"; do
  s=${skills[$i]}
  while [ ! -f "$run/${i}_$s/summary.json" ]; do sleep 20; done
  $py benchmarks/bc_table.py eval --policy.path "$run/${i}_$s/checkpoints/last/pretrained_model" \
      --label "ours: ROMAN experts (stage 2)" --out "$table" --episodes 200 --tasks "$s"
done
final=$run/6_pick_insert/checkpoints/last/pretrained_model
$py benchmarks/bc_table.py eval --policy.path "$final" --label "ours: ROMAN (stage-2 experts, BC MN)" \
    --out "$table" --episodes 100 --tasks S7 S4 S2 S1 &
$py benchmarks/bc_table.py eval --policy.path "$final" --label "ours: ROMAN (stage-2 experts, BC MN)" \
    --out "$table" --episodes 100 --tasks S6 S5 S3
wait
