#!/usr/bin/env bash
# Prints one line per (scene, method, options) render: the SHA-256 of the pixels of a small,
# fixed-seed render. Run it with two binaries and diff the outputs to check that a change leaves
# every image bit-identical:
#   scripts/image-hashes.sh old/wisp > before.txt
#   scripts/image-hashes.sh target/release/wisp > after.txt && diff before.txt after.txt
# About a minute on two cores (32x32, 2 passes of 64 light paths per configuration).
set -euo pipefail
wisp=${1:-target/release/wisp}
cd "$(dirname "$0")/.."
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

configs=(
  "--method pt"
  "--method vpl"
  "--method vpl --clamp 0.05"
  "--method wis-step"
  "--method wis-step --normalize none"
  "--method wis-step --normalize object"
  "--method wis-step --boundary-probes 0"
  "--method wis-path"
  "--method wis-path --normalize object"
  "--method wis-path --gather-model continue-occluded --normalize object"
  "--method wis-path --gather-model no-rr --normalize none"
  "--method ao"
  "--method normals"
)
scenes=$(ls -d scenes/*/ scenes/stiff/*/ | grep -v '/stiff/$' | sed 's:/$::')
for scene in $scenes; do
  [ -f "$scene/scene.toml" ] || continue
  case "$scene" in
    # 1.3M triangles: one configuration per weighting is enough to exercise the loader and BVH.
    *sphere-1m) set -- "--method pt" "--method wis-step" ;;
    *) set -- "${configs[@]}" ;;
  esac
  for config in "$@"; do
    # shellcheck disable=SC2086
    "$wisp" render "$scene" $config --resolution 32x32 --passes 2 --light-paths 64 --seed 7 \
      --quiet -o "$work/out.exr" > /dev/null 2> "$work/err" || { echo "$scene $config: FAILED"; cat "$work/err"; continue; }
    # The PNG preview is 8-bit and lossy; the EXR holds the f32 pixels losslessly.
    hash=$(sha256sum "$work/out.exr" | cut -c1-16)
    echo "$hash  $scene  $config"
  done
done
