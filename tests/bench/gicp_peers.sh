#!/usr/bin/env bash
# GICP engines like for like (ours, ours with the reference prebuilt, PV-GICP, PCL 1.13,
# Open3D 0.16) on a simulated 10 s street fragment. Installs libpcl-dev (about 3 min, 2.8 GB)
# and libopen3d-dev when missing.
set -euo pipefail
cd "$(dirname "$0")/../.."
B=${1:-build}
shift || true
for p in libpcl-dev libopen3d-dev; do
  if ! dpkg-query -W -f='${Status}' $p 2>/dev/null | grep -q "install ok installed"; then
    SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
    $SUDO apt-get install -y -qq --no-install-recommends $p >&2
  fi
done
cmake -S . -B "$B" > /dev/null
cmake --build "$B" --target bench_gicp_peers bench_gicp_open3d >&2
"$B/tests/bench_gicp_peers" "$@"
for n in 1 2; do OMP_NUM_THREADS=$n "$B/tests/bench_gicp_open3d" | tail -1; done
