#!/usr/bin/env bash
# Builds a libFuzzer target with clang (ASan + UBSan) and runs it for SECONDS (default 600)
# on its seed corpus: `las` (the file readers, LAS and LAZ files included; corpus/las) or
# `laz` (the LAZ chunk codec: decoding arbitrary chunks, exact encode/decode round trips;
# corpus/laz). Crashes land in tests/fuzz/corpus/regressions/ after triage; the replay
# tests run them in the normal suite.
#   tests/fuzz/run.sh [SECONDS] [JOBS] [las|laz]
set -euo pipefail
cd "$(dirname "$0")/../.."
SECONDS_TO_RUN=${1:-600}
JOBS=${2:-1}
TARGET=${3:-las}
case "$TARGET" in las|laz) ;; *) echo "run.sh: target must be las or laz" >&2; exit 2 ;; esac
for p in clang libclang-rt-14-dev; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || MISSING="${MISSING:-} $p"
done
if [ -n "${MISSING:-}" ]; then
  SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO=sudo
  $SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends $MISSING
fi
./scripts/setup.sh  # the other build dependencies
BUILD=build-fuzz
if [ ! -f "$BUILD/build.ninja" ]; then
  CC=clang CXX=clang++ cmake -S . -B "$BUILD" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DSSCREG_BUILD_FUZZ=ON -DSSCREG_SANITIZE=ON >&2
fi
cmake --build "$BUILD" --target "fuzz_$TARGET" >&2
WORK=tests/fuzz/corpus-run-$TARGET
mkdir -p "$WORK" tests/fuzz/artifacts
cp -n tests/fuzz/corpus/"$TARGET"/* "$WORK"/ 2>/dev/null || true
"$BUILD/tests/fuzz_$TARGET" "$WORK" -max_total_time="$SECONDS_TO_RUN" -jobs="$JOBS" -workers="$JOBS" \
  -max_len=65536 -artifact_prefix=tests/fuzz/artifacts/ -print_final_stats=1 2>&1 | tee "tests/fuzz/last-run-$TARGET.log" | tail -25
