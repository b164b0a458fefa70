#!/usr/bin/env bash
# The missing-mass table of the README: every WIS configuration on cornell-box and
# cornell-occluded at 64x64, 16 passes of 1024 light paths, seed 5, against the references.
# Prints the luminance error of the image mean and the statistics' mean D and escaped share.
set -euo pipefail
wisp=${WISP:-target/release/wisp}
tmp=$(mktemp -d)
for scene in cornell-box cornell-occluded; do
  mkdir -p "$tmp/$scene"
  sed -e 's/width = 256/width = 64/' -e 's/height = 256/height = 64/' \
      -e "s#mesh = \"#mesh = \"$PWD/scenes/$scene/#" "scenes/$scene/scene.toml" > "$tmp/$scene/scene.toml"
  ref=$(python3 -c "import json; m=json.load(open('scenes/$scene/reference.json'))['mean']; print(*m)")
  for cfg in "vpl rr-connect none" "wis-step rr-connect none" "wis-step rr-connect escape" \
             "wis-step rr-connect object" "wis-path rr-connect none" "wis-path rr-connect escape" \
             "wis-path rr-connect object" "wis-path continue-occluded none" \
             "wis-path continue-occluded escape" "wis-path continue-occluded object" \
             "wis-path no-rr none" "wis-path no-rr escape" "wis-path no-rr object"; do
    set -- $cfg
    "$wisp" render "$tmp/$scene" --method "$1" --gather-model "$2" --normalize "$3" --clamp 0 --passes 16 \
      --light-paths 1024 --seed 5 -o "$tmp/out.exr" --stats "$tmp/s.json" --quiet > /dev/null
    python3 - "$scene" "$cfg" "$tmp/s.json" $ref <<'PY'
import json, sys
scene, cfg, path, *ref = sys.argv[1:]
s = json.load(open(path))
lum = lambda v: 0.2126 * float(v[0]) + 0.7152 * float(v[1]) + 0.0722 * float(v[2])
err = (lum(s["image_mean"]) - lum(ref)) / lum(ref) * 100
print(f"{scene:18} {cfg:34} {err:+8.1f}%  D {s['mean_density']}  escaped {s['escaped_share']}")
PY
  done
done
rm -rf "$tmp"
