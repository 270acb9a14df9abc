#!/usr/bin/env bash
# Installs the Debian 12 packages debunch needs. Idempotent: does nothing when all are
# present. Run as root (or with sudo available).
set -euo pipefail

packages=(
  build-essential cmake pkg-config
  libtomlplusplus-dev nlohmann-json3-dev libcli11-dev libfmt-dev libeigen3-dev
  libzip-dev libssl-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  libopenmpi-dev openmpi-bin
  python3 python3-dev python3-numpy python3-matplotlib python3-pytest pybind11-dev
  libcpp-httplib-dev libsqlite3-dev chromium
  libprotobuf-dev protobuf-compiler tzdata
  sumo sumo-tools help2man
)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0

echo "setup: installing ${missing[*]}"
sudo_cmd=()
[ "$(id -u)" -eq 0 ] || sudo_cmd=(sudo)
export DEBIAN_FRONTEND=noninteractive
"${sudo_cmd[@]}" apt-get update -qq
"${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
