#!/usr/bin/env bash
# Debian's MuJoCo 2.2.2 against its own AVX build (`make fast-physics`), side by
# side: each bench runs under both libraries in one session, the order swapped
# every round, so machine drift falls on both columns alike.
# Usage: bench/physics.sh [ROUNDS] [BENCH...]   (default: 2 rounds of env mpc her rollout)
# Needs target/release/hammerlab (make build) and assets/physics/ (make fast-physics).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
rounds="${1:-2}"
shift || true
benches=("$@")
[ ${#benches[@]} -gt 0 ] || benches=(env mpc her rollout)
bin=target/release/hammerlab
[ -x "$bin" ] || { echo "bench/physics.sh: $bin is not built: run 'make build'" >&2; exit 1; }
[ -f assets/physics/libmujoco.so.2.2.2 ] || { echo "bench/physics.sh: run 'make fast-physics' first" >&2; exit 1; }
echo "# bench/physics.sh $rounds ${benches[*]} · $(date -u '+%Y-%m-%d %H:%M UTC') · $(nproc) cores · $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)"
for r in $(seq 1 "$rounds"); do
  order=(debian fast)
  [ $((r % 2)) -eq 0 ] && order=(fast debian)
  for b in "${benches[@]}"; do
    for lib in "${order[@]}"; do
      echo "--- round $r · bench $b · $(env -u LD_LIBRARY_PATH HAMMERLAB_PHYSICS=$lib "$bin" --version | sed 's/^[^:]*: //; s/ (.*//')"
      env -u LD_LIBRARY_PATH HAMMERLAB_PHYSICS="$lib" "$bin" bench "$b"
    done
  done
done
