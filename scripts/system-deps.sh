#!/usr/bin/env bash
# Install the Debian packages the integration tests need (Mesa for off-screen VTK, Xvfb for
# ParaView screenshots, Chromium for the browser tests, ParaView itself and the numpy + scipy of
# its Python, which the filvtk plugin runs on), when running as root with apt-get and they are
# missing. Otherwise say what is missing and how to get it.
set -euo pipefail
# `system-deps.sh render`: only what off-screen rendering needs (make demo).
pkgs=(libegl1 libgl1-mesa-dri libosmesa6)
if [ "${1:-all}" != render ]; then
  pkgs+=(xvfb xauth chromium paraview python3-paraview python3-numpy python3-scipy)
fi
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0
if [ "$(id -u)" -eq 0 ] && command -v apt-get >/dev/null; then
  echo "installing Debian packages: ${missing[*]}"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
else
  echo "note: integration tests need: sudo apt-get install ${missing[*]} (they will skip without)" >&2
fi
