#!/usr/bin/env bash
# The main job on the embedded default (no external services): simulate an urban MLS drive
# with its reference and ground truth, start sscregd (SQLite jobs, local blobs, the
# reference in memory) on loopback, submit the drive through the client, watch it, fetch the
# results and print their accuracy against the truth. Set-up (packages, build) included.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
BUILD_DIR=${SSCREG_BUILD_DIR:-build}
OUT=${1:-out/demo}
PRESET=${PRESET:-street}
SEED=${SEED:-1}
SSCREG="$BUILD_DIR/client/sscreg"
SSCREGD="$BUILD_DIR/server/sscregd"
mkdir -p "$OUT"
echo "== simulating preset '$PRESET' (seed $SEED) into $OUT" >&2
"$SSCREG" simulate --preset "$PRESET" --seed "$SEED" --out "$OUT" > "$OUT/summary.json"
"$SSCREG" info --brief "$OUT/source.las" "$OUT/reference.las"

echo "== starting sscregd on 127.0.0.1 (data in $OUT/daemon, log in $OUT/daemon.log)" >&2
rm -f "$OUT/daemon.port"
"$SSCREGD" --listen 127.0.0.1:0 --port-file "$OUT/daemon.port" --data-dir "$OUT/daemon" \
  --reference "$OUT/reference.las" 2> "$OUT/daemon.log" &
DAEMON=$!
trap 'kill -TERM $DAEMON 2>/dev/null; wait $DAEMON 2>/dev/null || true' EXIT
for _ in $(seq 200); do [ -s "$OUT/daemon.port" ] && break; sleep 0.05; done
[ -s "$OUT/daemon.port" ] || { cat "$OUT/daemon.log" >&2; echo "sscregd did not start" >&2; exit 1; }
export SSCREG_SERVER="127.0.0.1:$(cat "$OUT/daemon.port")"

echo "== submitting the drive (SSC fragments, coarse check, PV-GICP) and following it" >&2
JOB=$("$SSCREG" submit "$OUT/source.las" --trajectory "$OUT/trajectory.csv" --name "demo $PRESET" --wait | tail -1)
"$SSCREG" fetch "$JOB" --out "$OUT/registration"
"$SSCREG" list

echo "== accuracy against the simulator's truth (per-fragment RMS error, m)" >&2
"$SSCREG" evaluate --truth "$OUT" --out "$OUT/registration" > "$OUT/registration/evaluation.json"
grep -A11 '"summary"' "$OUT/registration/evaluation.json"
echo "== the corrected cloud (registered.las) against the truth" >&2
grep -E '"(rms_m|max_boundary_step_m|apply|quality_agreement_max_m)"' "$OUT/registration/evaluation.json"
echo "Job $JOB. Outputs in $OUT: source.las (the drifting drive), reference.las, truth.las/truth.json" >&2
echo "(docs/SIMULATOR.md); registration/report.html (open it in a browser), report.json and registered.las" >&2
echo "fetched from sscregd (docs/REPORT.md explains them)." >&2
