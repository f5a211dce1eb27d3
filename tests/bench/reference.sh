#!/usr/bin/env bash
# Reference loading at city scale (docs/BENCHMARKS.md): two simulated city references
# (seeds 1 and 2, ~25 M points each, the same streets: ~50 M points together), loaded whole
# (from the files, then from the cache) and tiled (tile cache built, then opened, then a
# drive's index assembled) within a memory budget.
#   tests/bench/reference.sh [OUT_DIR] [BUDGET_MB] [TILE_M]   (default /tmp/bigref 1024 200)
set -euo pipefail
cd "$(dirname "$0")/../.."
OUT=${1:-/tmp/bigref}
BUDGET=${2:-1024}
TILE=${3:-200}
./scripts/setup.sh
cmake --build build --target bench_reference sscreg >/dev/null
for s in 1 2; do
  if [ ! -f "$OUT/city$s/reference.las" ]; then
    build/client/sscreg simulate --preset city --seed $s --out "$OUT/city$s" > /dev/null
    rm -f "$OUT/city$s/source.las" "$OUT/city$s/truth.las"  # only the reference is needed
  fi
done
REFS=("$OUT/city1/reference.las" "$OUT/city2/reference.las")
rm -f "$OUT/ref.cache" "$OUT/ref.tiles"
build/tests/bench_reference whole "$OUT/ref.cache" "${REFS[@]}"
build/tests/bench_reference tiled "$OUT/ref.tiles" "$BUDGET" "$TILE" "${REFS[@]}"
build/tests/bench_reference tiled "$OUT/ref.tiles" "$BUDGET" "$TILE" "${REFS[@]}"
build/tests/bench_reference tiled "$OUT/ref.tiles" $((BUDGET * 4)) "$TILE" "${REFS[@]}"
