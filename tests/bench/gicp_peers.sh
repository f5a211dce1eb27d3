#!/usr/bin/env bash
# GICP engines like for like (ours, ours with the reference prebuilt, PV-GICP, PCL 1.13) on a
# simulated 10 s street fragment. Installs libpcl-dev (about 3 min, 2.8 GB) when missing.
set -euo pipefail
cd "$(dirname "$0")/../.."
B=${1:-build}
shift || true
if ! dpkg-query -W -f='${Status}' libpcl-dev 2>/dev/null | grep -q "install ok installed"; then
  SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  $SUDO apt-get install -y -qq --no-install-recommends libpcl-dev >&2
fi
cmake -S . -B "$B" > /dev/null
cmake --build "$B" --target bench_gicp_peers >&2
"$B/tests/bench_gicp_peers" "$@"
