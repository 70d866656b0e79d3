#!/usr/bin/env bash
# Side-by-side learner timings: hammerlab (candle) vs PyTorch CPU, interleaved
# so that both see the same machine load. Usage:
#   PY=/tmp/venv-torch/bin/python bench/compare.sh [repeats] [rounds]
# Needs CARGO_TARGET_DIR (or the default target/) and a venv with bench/requirements.txt.
set -euo pipefail
cd "$(dirname "$0")/.."
REPS=${1:-3}
ROUNDS=${2:-5}
PY=${PY:-python3}
cargo bench -j2 --bench learner --bench learner_sysalloc --no-run >/dev/null 2>&1
for r in $(seq "$REPS"); do
  echo "=== repeat $r (load $(cut -d" " -f1-3 /proc/loadavg))"
  echo "--- hammerlab, mimalloc, RAYON_NUM_THREADS=1"
  BENCH_ROUNDS=$ROUNDS RAYON_NUM_THREADS=1 CANDLE_NUM_THREADS=1 \
    cargo bench -j2 --bench learner 2>&1 | grep -E " ms$| us$"
  if [ -n "${WITH_RAYON2:-}" ]; then
    echo "--- hammerlab, mimalloc, RAYON_NUM_THREADS=2 (gemm on 2 threads)"
    BENCH_ROUNDS=$ROUNDS RAYON_NUM_THREADS=2 CANDLE_NUM_THREADS=2 \
      cargo bench -j2 --bench learner 2>&1 | grep -E " ms$| us$"
  fi
  echo "--- hammerlab, glibc malloc, RAYON_NUM_THREADS=1"
  BENCH_ROUNDS=$ROUNDS RAYON_NUM_THREADS=1 CANDLE_NUM_THREADS=1 \
    cargo bench -j2 --bench learner_sysalloc 2>&1 | grep -E " ms$| us$"
  echo "--- pytorch, 2 threads"
  "$PY" bench/torch_learner.py --rounds "$ROUNDS" | grep -E " ms$| us$"
  echo "--- pytorch, 1 thread"
  "$PY" bench/torch_learner.py --rounds "$ROUNDS" --threads 1 | grep -E " ms$| us$"
  if [ -n "${WITH_FREEZE:-}" ]; then
    echo "--- pytorch, 2 threads, critic frozen in actor loss"
    "$PY" bench/torch_learner.py --rounds "$ROUNDS" --freeze-critic | grep -E " ms$| us$"
  fi
done
