#!/usr/bin/env bash
# Table 1b's noise sweep for one checkpoint: the experts alone and scenarios at the paper's levels under its noise
# model (sigma = L/3 clipped at +-L), N episodes per cell (default 100), mean actions, seeds 100000.. (the table's).
# Two lanes, one per core; resumable cell by cell (benchmarks/bc_table.py keeps each finished cell, one parts folder
# per level). Put RESULTS beside the checkpoint's 0.5 cm table (bc_eval.sh's) and its row joins the sweep.
#
#   bash benchmarks/noise_sweep.sh CKPT RESULTS "LABEL"       # run in the folder CKPT is relative to
#
# LEVELS (default "0 1.0 1.5 2.0 2.5"), SCENARIOS (default "S1 S4 S7"), N (default 100).
set -euo pipefail
CKPT=${1:?the checkpoint}
RES=${2:?the results folder}
LABEL=${3:?the row label, e.g. "ours: ROMAN (stage 2)"}
ROOT=$(cd "$(dirname "$0")/.." && pwd)
PY=${PY:-$ROOT/.venv/bin/python}
case $PY in /*) ;; *) PY=$(pwd)/$PY ;; esac
B=$ROOT/benchmarks/bc_table.py
mkdir -p "$RES"
RES=$(cd "$RES" && pwd)
export MUJOCO_GL=${MUJOCO_GL:-egl} OMP_NUM_THREADS=1
LEVELS=${LEVELS:-0 1.0 1.5 2.0 2.5}
SCEN=${SCENARIOS:-S1 S4 S7}
N=${N:-100}
# lane 1: the longest scenario and the short ones; lane 2: the others and the experts
LONG=$(echo $SCEN | tr ' ' '\n' | tail -1)
REST=$(echo $SCEN | tr ' ' '\n' | head -n -1 | tr '\n' ' ')
( for L in $LEVELS; do
    "$PY" "$B" eval --policy.path "$CKPT" --label "$LABEL" --out "$RES" --episodes "$N" --noise-cm "$L" --tasks $LONG
  done ) > "$RES/sweep_lane1.log" 2>&1 &
( for L in $LEVELS; do
    [ -n "$REST" ] && "$PY" "$B" eval --policy.path "$CKPT" --label "$LABEL" --out "$RES" --episodes "$N" \
        --noise-cm "$L" --tasks $REST
    "$PY" "$B" eval --policy.path "$CKPT" --label "$LABEL" --out "$RES" --episodes "$N" --noise-cm "$L" \
        --tasks pull_open pick_drop rotate_open pick_place pick_insert push push_button
  done ) > "$RES/sweep_lane2.log" 2>&1 &
wait
"$PY" "$B" render --out "$RES" --command "bash benchmarks/noise_sweep.sh $CKPT $(basename "$RES") \"$LABEL\" (LEVELS=\"$LEVELS\" SCENARIOS=\"$SCEN\" N=$N)"
