#!/usr/bin/env bash
# Foundation benchmarks (docs/BENCHMARKS.md): simulator throughput per preset and thread
# count, `sscreg info` and `sscreg convert` throughput on a large LAS, build times.
#   tests/bench/foundation.sh [OUT_DIR]     (default /tmp/sscreg-bench; needs ~12 GB of disk)
set -euo pipefail
cd "$(dirname "$0")/../.."
OUT=${1:-/tmp/sscreg-bench}
mkdir -p "$OUT"
./scripts/setup.sh
S=build/client/sscreg
now() { date +%s.%N; }
field() { grep -E "\"$2\":" "$1" | head -1 | sed -E 's/.*: *([0-9.e+-]+).*/\1/'; }
calc() { awk "BEGIN { printf \"%.4g\", $1 }"; }

echo "| preset | threads | source points | reference points | wall s | points/s |"
echo "|---|---|---|---|---|---|"
for spec in "street 1" "street 2" "city 2"; do
  set -- $spec
  "$S" simulate --preset "$1" --seed 1 --threads "$2" --out "$OUT/$1" > "$OUT/$1-$2.json"
  src=$(field "$OUT/$1-$2.json" source_points); ref=$(field "$OUT/$1-$2.json" reference_points)
  secs=$(field "$OUT/$1-$2.json" seconds); pps=$(field "$OUT/$1-$2.json" points_per_s)
  echo "| $1 | $2 | $src | $ref | $(calc "$secs") | $(calc "$pps") |"
done

LAS="$OUT/city/source.las"
n=$(field "$OUT/city-2.json" source_points)
size=$(stat -c %s "$LAS")
sync; t0=$(now); "$S" info "$LAS" > /dev/null; t1=$(now)
echo "info: $n points ($size bytes) in $(calc "$t1 - $t0") s = $(calc "$n / ($t1 - $t0)") points/s, $(calc "$size / ($t1 - $t0) / 1e6") MB/s"
t0=$(now); "$S" convert "$LAS" "$OUT/copy.las" 2> /dev/null; t1=$(now)
echo "convert LAS->LAS: $(calc "$t1 - $t0") s = $(calc "$n / ($t1 - $t0)") points/s"
rm -f "$OUT/copy.las"
