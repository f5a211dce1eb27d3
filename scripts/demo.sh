#!/usr/bin/env bash
# The main job on the embedded default: simulate an urban MLS drive with its reference and
# ground truth, then summarise what was produced. Set-up (packages, build) included.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
BUILD_DIR=${SSCREG_BUILD_DIR:-build}
OUT=${1:-out/demo}
PRESET=${PRESET:-street}
SEED=${SEED:-1}
SSCREG="$BUILD_DIR/client/sscreg"
mkdir -p "$OUT"
echo "== simulating preset '$PRESET' (seed $SEED) into $OUT" >&2
"$SSCREG" simulate --preset "$PRESET" --seed "$SEED" --out "$OUT" > "$OUT/summary.json"
echo "== summary" >&2
cat "$OUT/summary.json"
echo "== files" >&2
"$SSCREG" info --brief "$OUT/source.las" "$OUT/reference.las"
echo "== registering the drive to the reference (SSC fragments, PV-GICP)" >&2
"$SSCREG" register --source "$OUT/source.las" --reference "$OUT/reference.las" \
  --trajectory "$OUT/trajectory.csv" --out "$OUT/registration"
echo "== accuracy against the simulator's truth (per-fragment RMS error, m)" >&2
"$SSCREG" evaluate --truth "$OUT" --out "$OUT/registration" > "$OUT/registration/evaluation.json"
grep -A8 '"summary"' "$OUT/registration/evaluation.json"
echo "Outputs in $OUT: source.las (the drifting drive), reference.las, truth.las/truth.json (ground" >&2
echo "truth, docs/SIMULATOR.md); registration/report.json, registration/registered.las." >&2
