#!/usr/bin/env bash
# SPDX-License-Identifier: BSD-3-Clause
# Installs the Debian (bookworm) packages flowslam builds against, only those that are missing.
# Runs apt-get directly as root, through sudo otherwise. Training tools (tools/training) also need python3-torch,
# and opencv-doc's example photographs serve as textures (train.py --texture-dir): pass --training to add them.
set -euo pipefail
packages=(cmake ninja-build g++ pkg-config libeigen3-dev libceres-dev libopencv-dev catch2 libbenchmark-dev)
if [[ "${1:-}" == "--training" ]]; then packages+=(python3-torch python3-numpy opencv-doc); fi

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]} == 0)); then
  echo "install-deps: all ${#packages[@]} packages present"
  exit 0
fi
as_root=()
if [[ $(id -u) -ne 0 ]]; then as_root=(sudo); fi
echo "install-deps: installing ${missing[*]}"
"${as_root[@]}" apt-get update -qq
DEBIAN_FRONTEND=noninteractive "${as_root[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
