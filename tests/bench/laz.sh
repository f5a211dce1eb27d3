#!/usr/bin/env bash
# LAZ codec benchmark (docs/BENCHMARKS.md): decode and encode throughput per core and
# with 2 threads across chunks, the reader to a cloud, compression ratios, on the real
# LAZ samples and on the simulated street drive compressed by our writer.
#   tests/bench/laz.sh [OUT_DIR]     (default /tmp/sscreg-bench-laz)
set -euo pipefail
cd "$(dirname "$0")/../.."
OUT=${1:-/tmp/sscreg-bench-laz}
mkdir -p "$OUT"
./scripts/setup.sh
cmake --build build --target bench_laz sscreg >/dev/null
S=build/client/sscreg
R=../shared/data/real
[ -f "$OUT/street/source.las" ] || "$S" simulate --preset street --seed 1 --out "$OUT/street" > /dev/null
"$S" convert "$OUT/street/source.las" "$OUT/street.laz"
build/tests/bench_laz --threads 2 --repeat 3 \
  "$R/pdal_autzen/autzen_trim.laz" "$R/unavco_lone_star/lone-star.laz" "$R/unavco_lone_star/lone-star.copc.laz" \
  "$R/ign_lidarhd/las_with_several_extra_byte_bloc.laz" "$OUT/street.laz"
