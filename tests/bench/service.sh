#!/usr/bin/env bash
# Service benchmark: starts sscregd on loopback with the street preset's reference, measures
# the reference load (time, memory), upload throughput and GetJob latency while two jobs run.
# Figures go to docs/BENCHMARKS.md by hand. Usage: tests/bench/service.sh [BUILD_DIR]
set -euo pipefail
cd "$(dirname "$0")/../.."
B=${1:-build}
S=/tmp/sscreg-bench/street
[ -f "$S/source.las" ] || "$B/client/sscreg" simulate --preset street --seed 1 --out "$S" > /dev/null
D=$(mktemp -d)
trap 'kill -TERM $PID 2>/dev/null; wait $PID 2>/dev/null; rm -rf "$D"' EXIT
rss() { awk '/VmRSS/ {print $2}' "/proc/$1/status"; }
"$B/server/sscregd" --listen 127.0.0.1:0 --port-file "$D/port" --data-dir "$D/data" --reference "$S/reference.las" \
  --workers 2 2> "$D/log" &
PID=$!
for _ in $(seq 200); do [ -s "$D/port" ] && break; sleep 0.05; done
before=$(rss $PID)
until grep -q "reference loaded" "$D/log"; do sleep 0.1; done
echo "reference: $(grep 'reference loaded' "$D/log" | sed 's/.*reference loaded: //')"
after=$(rss $PID)
echo "daemon RSS: ${before} kB before the reference, ${after} kB after"
"$B/tests/bench_service" --server "127.0.0.1:$(cat "$D/port")" --drive "$S/source.las" --trajectory "$S/trajectory.csv"
grep "upload of" "$D/log" | sed "s/.*: upload/upload/"
