#!/usr/bin/env bash
# Installs every Debian 12 package the build and the tests need (only what is missing),
# then configures and builds sscreg in build/ (Release, Ninja, ccache). Idempotent.
set -euo pipefail
cd "$(dirname "$0")/.."

PACKAGES=(
  g++ cmake ninja-build pkgconf ccache git
  libeigen3-dev libtbb-dev libfmt-dev libspdlog-dev nlohmann-json3-dev libcli11-dev libnanoflann-dev libproj-dev
  libgtest-dev libgmock-dev
  libgrpc++-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler libssl-dev libsqlite3-dev libyaml-cpp-dev prometheus-cpp-dev
  grpc-proto python3-grpcio python3-protobuf libcpp-httplib-dev
  chromium libpqxx-dev postgresql
)

missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  SUDO=""
  [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  echo "setup: installing ${missing[*]}" >&2
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >&2
fi

BUILD_DIR=${SSCREG_BUILD_DIR:-build}
export CCACHE_DIR=${CCACHE_DIR:-$HOME/.ccache}
if [ ! -f "$BUILD_DIR/build.ninja" ]; then
  cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=Release >&2
fi
cmake --build "$BUILD_DIR" -j "$(nproc)" >&2
