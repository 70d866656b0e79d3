#!/usr/bin/env bash
# PPO wall time against the physics floor (issue "Both cores for simulation").
# On an idle machine, one after the other in one script:
#   1. `hammerlab bench rollout` (the floor: bare mj_step on every core),
#   2. a 1M-frame PPO run with num_envs=4 env_threads=2 (evaluation on the same two threads),
#   3. the same seed with num_envs=1 (the course's single env),
# then the wall times, each ÷ the two-core floor × the run's mj_steps, and 2 ÷ 3.
# Usage: bench/ppo_wall.sh [seed] [out_dir]   (about 15 minutes; writes under out_dir)
set -euo pipefail
cd "$(dirname "$0")/.."
SEED=${1:-16}
OUT=${2:-/tmp/hammerlab-ppo-wall}
BIN=${BIN:-target/release/hammerlab}
[ -x "$BIN" ] || cargo build --release --bin hammerlab
mkdir -p "$OUT"
echo "load before: $(cut -d' ' -f1-3 /proc/loadavg)"
"$BIN" bench rollout --amount 8000 | tee "$OUT/rollout.txt"
floor=$(grep -E "physics floor, [0-9]+ threads" "$OUT/rollout.txt" | awk '{print $5}')
run() { # name, overrides...
  local name=$1; shift
  rm -rf "$OUT/$name"
  "$BIN" --config on_policy seed="$SEED" "$@" run_dir="$OUT/$name" > "$OUT/$name.log" 2>&1
  grep "on_policy done" "$OUT/$name.log"
}
run vec4 num_envs=4 env_threads=2
run one num_envs=1
echo "load after: $(cut -d' ' -f1-3 /proc/loadavg)"
t4=$(grep -oE "frames in [0-9.]+ s" "$OUT/vec4.log" | awk '{print $3}')
t1=$(grep -oE "frames in [0-9.]+ s" "$OUT/one.log" | awk '{print $3}')
# mj_steps of the 1M-frame run with the course's env settings: 5 per frame, of training and of
# the evaluations (rows of eval.csv x 50 episodes x 100 frames), and with the resets' 300 more
# per 100-frame episode (the hand settle and the zero-action steps: 800 mj_steps an episode).
evals=$(( $(wc -l < "$OUT/vec4/eval.csv") - 1 ))
awk -v t4="$t4" -v t1="$t1" -v f="$floor" -v evals="$evals" 'BEGIN {
  train = 5e6 / f; ev = evals * 50 * 100 * 5 / f; resets = (10000 + evals * 50) * 300 / f;
  printf "two-core floor %.0f mj_step/s: training 5M mj_steps %.0f s; + %d evaluations %.0f s; + resets %.0f s = %.0f s\n", f, train, evals, ev, resets, train + ev + resets;
  printf "num_envs=4 env_threads=2: %.1f s = %.2f x the 5M floor, %.2f x all of the run\x27s mj_steps\n", t4, t4 / train, t4 / (train + ev + resets);
  printf "num_envs=1:               %.1f s = %.2f x the 5M floor, %.2f x all of them\n", t1, t1 / train, t1 / (train + ev + resets);
  printf "ratio 4x2 / 1x1: %.3f\n", t4 / t1 }' | tee "$OUT/summary.txt"
