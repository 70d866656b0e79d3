#!/usr/bin/env bash
# Same seed, same numbers: runs every job briefly with two hammerlab binaries and
# compares their CSVs cell for cell, leaving out the columns that measure time.
# For a restructuring that must not change behaviour:
#
#   cp target/release/hammerlab /tmp/hammerlab-before    # before the change
#   ...change, cargo build --release...
#   tests/same_csvs.sh /tmp/hammerlab-before target/release/hammerlab
#
# Exit 0 when every job's CSVs agree; otherwise it names the files and cells that differ.
set -euo pipefail
cd "$(dirname "$0")/.."
[ $# -eq 2 ] || { echo "usage: tests/same_csvs.sh OLD_BINARY NEW_BINARY" >&2; exit 2; }
old=$(realpath "$1"); new=$(realpath "$2")
out=$(mktemp -d /tmp/same_csvs.XXXXXX)
# job name | overrides (short runs; one thread where threads could change float order)
jobs=(
  "gridworld|num_episodes=300"
  "policy_iteration|"
  "tabular|num_train_steps=3000 eval_every=1000 num_eval_episodes=5"
  "dqn|num_train_steps=1500 eval_every=500 num_eval_episodes=5"
  "a2c|episodes=15"
  "mpc|duration=0.2"
  "off_policy|num_train_frames=600 eval_every_frames=300 num_eval_episodes=2 pretrain_steps=20 eval_workers=1"
  "on_policy|num_train_frames=1120 rollout_length=140 batch_size=70 pretrain_steps=20 eval_every_frames=560 num_eval_episodes=2 eval_workers=1 agent.hidden_dim=16"
  "her|n_epochs=2 n_cycles=2 batches_per_cycle=5 num_eval_episodes=2"
  "her_report|n_epochs=1 n_cycles=2 num_eval_episodes=2"
)
fail=0
for j in "${jobs[@]}"; do
  name=${j%%|*}; args=${j#*|}
  for side in old new; do
    bin=$old; [ $side = new ] && bin=$new
    # shellcheck disable=SC2086
    RAYON_NUM_THREADS=1 "$bin" --config "$name" $args "run_dir=$out/$side/$name" >"$out/$side-$name.log" 2>&1 \
      || { echo "same_csvs: $name failed with $side ($bin): see $out/$side-$name.log" >&2; fail=1; continue 2; }
  done
  python3 - "$out/old/$name" "$out/new/$name" "$name" <<'PY' || fail=1
import csv, re, sys, pathlib
a, b, name = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2]), sys.argv[3]
timing = re.compile(r"time|per_s|_s$|_ms|fps|elapsed|wall")
fa = sorted(p.relative_to(a) for p in a.rglob("*.csv"))
fb = sorted(p.relative_to(b) for p in b.rglob("*.csv"))
if fa != fb:
    print(f"same_csvs: {name}: different CSV files: {fa} vs {fb}"); sys.exit(1)
bad = 0
for rel in fa:
    ra = list(csv.reader(open(a / rel))); rb = list(csv.reader(open(b / rel)))
    if not ra or not rb or ra[0] != rb[0] or len(ra) != len(rb):
        print(f"same_csvs: {name}/{rel}: header or row count differ ({len(ra)} vs {len(rb)} rows)"); bad = 1; continue
    keep = [i for i, c in enumerate(ra[0]) if not timing.search(c)]
    for r, (x, y) in enumerate(zip(ra[1:], rb[1:]), start=2):
        diff = [ra[0][i] for i in keep if x[i] != y[i]]
        if diff:
            print(f"same_csvs: {name}/{rel} line {r}: {', '.join(diff)} differ"); bad = 1; break
n = sum(len(list(open(a / rel))) - 1 for rel in fa)
print(f"same_csvs: {name}: {'DIFFERENT' if bad else 'same'} ({len(fa)} CSV files, {n} rows)")
sys.exit(bad)
PY
done
if [ $fail -eq 0 ]; then rm -rf "$out"; else echo "same_csvs: runs kept in $out" >&2; fi
exit $fail
