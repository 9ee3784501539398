#!/usr/bin/env bash
# Installs Spiral's build dependencies from Debian 12 packages and builds the
# release preset (-march=native: tuned for the machine it builds on; the portable
# preset is for packaging). Idempotent: a second run only rebuilds what changed.
set -euo pipefail
cd "$(dirname "$0")/.."
pkgs=(build-essential cmake pkg-config libeigen3-dev libtbb-dev libboost-dev libsqlite3-dev
      sqlite3 catch2 liberfa-dev libtomlplusplus-dev libcli11-dev nlohmann-json3-dev libfmt-dev
      python3 python3-matplotlib openmpi-bin libopenmpi-dev)
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "setup: installing ${missing[*]}"
  SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO=sudo
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi
cmake --preset release >/dev/null
cmake --build --preset release
