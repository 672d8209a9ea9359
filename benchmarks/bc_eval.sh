#!/usr/bin/env bash
# The BC-only table at the paper's evaluation sizes for one `lerobot-roman run` output folder: ROMAN's experts alone
# (N = 200 each), S1..S4 (N = 100 each) and S5..S7 (N = N_LONG, default 50: a failing chain runs to its time limit
# of 1,500-2,100 decisions), and the monolithic baseline on S1..S7 (N = 50), at the paper's 0.5 cm
# (its noise model), seeds 100000.. (never a demonstration or selection seed). Two lanes, one per core; resumable
# cell by cell (benchmarks/bc_table.py keeps each finished cell).
#
#   bash benchmarks/bc_eval.sh OUT RESULTS      # e.g. OUT=outputs/roman_run RESULTS=benchmarks/results/bc_v2
set -euo pipefail
OUT=${1:?the lerobot-roman run output folder}
RES=${2:?the results folder}
ROOT=$(cd "$(dirname "$0")/.." && pwd)
PY=${PY:-$ROOT/.venv/bin/python}
case $PY in /*) ;; *) PY=$(pwd)/$PY ;; esac
B=$ROOT/benchmarks/bc_table.py
mkdir -p "$RES"
RES=$(cd "$RES" && pwd)
cd "$OUT"  # checkpoints are named relative to the run's folder in the table
ROMAN=bc/moe/gating/checkpoints/last/pretrained_model
MONO=bc/monolithic/checkpoints/last/pretrained_model
export MUJOCO_GL=${MUJOCO_GL:-egl} OMP_NUM_THREADS=1
( "$PY" "$B" eval --policy.path $ROMAN --label "ours: ROMAN (BC)" --out "$RES" --episodes 100 --tasks S4
  "$PY" "$B" eval --policy.path $ROMAN --label "ours: ROMAN (BC)" --out "$RES" --episodes 200 \
      --tasks pull_open pick_drop rotate_open pick_place pick_insert push push_button
  "$PY" "$B" eval --policy.path $ROMAN --label "ours: ROMAN (BC)" --out "$RES" --episodes "${N_LONG:-50}" \
      --tasks S5 S6 S7 ) > "$RES/lane1.log" 2>&1 &
( "$PY" "$B" eval --policy.path $ROMAN --label "ours: ROMAN (BC)" --out "$RES" --episodes 100 --tasks S1 S2 S3
  "$PY" "$B" eval --policy.path $MONO --label "ours: monolithic (BC)" --out "$RES" --episodes 50 \
      --tasks S1 S2 S3 S4 S5 S6 S7 ) > "$RES/lane2.log" 2>&1 &
wait
"$PY" "$B" render --out "$RES" --command "bash benchmarks/bc_eval.sh <OUT> $(basename "$RES") (in <OUT>: checkpoints relative to it)"
