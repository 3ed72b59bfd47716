#!/bin/bash
# One worker of a reproduction shared by several processes (start one per core):
#     bash scripts/reproduce_worker.sh OUT [PRESET]  &   bash scripts/reproduce_worker.sh OUT [PRESET]
# Each takes the next run nobody has claimed (mkdir OUT/claims/RUN is atomic), trains and
# evaluates it with one torch thread (two OpenMP threads per process stall each other on a shared
# machine), and moves on. Re-running continues: an interrupted run resumes from its checkpoints
# once its claim is removed (rmdir OUT/claims/RUN). Afterwards, for the cost table and the report:
#     stereonav reproduce --preset PRESET --out OUT
set -u
OUT=${1:?usage: reproduce_worker.sh OUT [PRESET]}
PRESET=${2:-cpu}
export MUJOCO_GL=${MUJOCO_GL:-egl}
mkdir -p "$OUT/claims"
for r in $(stereonav reproduce --list-runs); do
  mkdir "$OUT/claims/$r" 2>/dev/null || continue
  echo "[worker $$] $(date +%T) claims $r"
  if ! stereonav reproduce --preset "$PRESET" --out "$OUT" --only "$r" --threads 1 --skip-cost --no-progress; then
    echo "[worker $$] $(date +%T) run $r FAILED (its claim stays; rmdir $OUT/claims/$r to retry)"
  fi
done
