#!/usr/bin/env bash
# The BC-only table at the paper's evaluation sizes for one `lerobot-roman run` output folder: ROMAN on S1..S7
# (N = N_SCEN, default 100 each), its experts alone (N = 200 each; EXPERTS=0 skips them, e.g. when the experts'
# weights are byte-identical to an evaluated run's and its parts are copied in), and the monolithic baseline on
# S1..S7 (N = N_MONO, default 50), at the paper's 0.5 cm (its noise model), seeds 100000.. (never a demonstration
# or selection seed). Two lanes, one per core; resumable cell by cell (benchmarks/bc_table.py keeps each finished
# cell).
#
#   bash benchmarks/bc_eval.sh OUT RESULTS      # e.g. OUT=outputs/roman_run RESULTS=benchmarks/results/bc_v3
#
# Other checkpoints of the run folder (e.g. `lerobot-roman run --full`'s stage 2): ROMAN=… MONO=… (relative to
# OUT) and their row labels LABEL_ROMAN=… LABEL_MONO=….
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
ROMAN=${ROMAN:-bc/moe/gating/checkpoints/last/pretrained_model}
MONO=${MONO:-bc/monolithic/checkpoints/last/pretrained_model}
LR=${LABEL_ROMAN:-ours: ROMAN (BC)}
LM=${LABEL_MONO:-ours: monolithic (BC)}
export MUJOCO_GL=${MUJOCO_GL:-egl} OMP_NUM_THREADS=1
N_SCEN=${N_SCEN:-100}
( "$PY" "$B" eval --policy.path $ROMAN --label "$LR" --out "$RES" --episodes "$N_SCEN" --tasks S7 S5 S3 S1
  if [ "${EXPERTS:-1}" = 1 ]; then
    "$PY" "$B" eval --policy.path $ROMAN --label "$LR" --out "$RES" --episodes 200 \
        --tasks pull_open pick_drop rotate_open pick_place pick_insert push push_button
  fi ) > "$RES/lane1.log" 2>&1 &
( "$PY" "$B" eval --policy.path $ROMAN --label "$LR" --out "$RES" --episodes "$N_SCEN" --tasks S6 S4 S2
  "$PY" "$B" eval --policy.path $MONO --label "$LM" --out "$RES" --episodes "${N_MONO:-50}" \
      --tasks S1 S2 S3 S4 S5 S6 S7 ) > "$RES/lane2.log" 2>&1 &
wait
"$PY" "$B" render --out "$RES" --command "bash benchmarks/bc_eval.sh <OUT> $(basename "$RES") (in <OUT>: checkpoints relative to it)"
