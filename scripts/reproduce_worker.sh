#!/bin/bash
# One worker of a reproduction shared by several processes (start one per core):
#     bash scripts/reproduce_worker.sh OUT [PRESET [REPRODUCE ARGS...]] &   (twice)
# e.g. bash scripts/reproduce_worker.sh runs/cpu cpu --seeds 1 2
# Each takes the next run nobody has claimed (mkdir OUT/claims/RUN is atomic), trains and
# evaluates it with one torch thread (two OpenMP threads per process stall each other on a shared
# machine), and moves on: the trained runs first, then the evaluated-only ones (the planner); one
# that reads another run's model (planner-snn reads snn's) waits until that run is trained.
# Re-running continues: an interrupted run resumes from its checkpoints once its claim is removed
# (rmdir OUT/claims/RUN). Afterwards, for the cost table and the report:
#     stereonav reproduce --preset PRESET --out OUT [REPRODUCE ARGS...]
set -u
OUT=${1:?usage: reproduce_worker.sh OUT [PRESET [REPRODUCE ARGS...]]}
PRESET=${2:-cpu}
shift $(( $# < 2 ? $# : 2 ))
export MUJOCO_GL=${MUJOCO_GL:-egl}
mkdir -p "$OUT/claims"
stereonav reproduce --list-runs | while read -r r after; do
  mkdir "$OUT/claims/$r" 2>/dev/null || continue
  echo "[worker $$] $(date +%T) claims $r"
  if [ -n "${after:-}" ]; then
    until grep -q "\"train:$after\"" "$OUT/reproduce.json" 2>/dev/null; do
      echo "[worker $$] $(date +%T) $r waits for the $after run to be trained"
      sleep 300
    done
  fi
  if ! stereonav reproduce --preset "$PRESET" --out "$OUT" --only "$r" --threads 1 --skip-cost --no-progress "$@" < /dev/null; then
    echo "[worker $$] $(date +%T) run $r FAILED (its claim stays; rmdir $OUT/claims/$r to retry)"
  fi
done
