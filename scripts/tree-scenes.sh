#!/usr/bin/env bash
# The light tree with a million VPLs per pass on the dense scenes of issue 13, for the README's
# "Light tree": for each scene, its default render, the compensated VPL sum (full sum, the
# allocation's light paths) and the same through the tree with about 1M VPLs per pass (K = 32
# draws per camera sample), each for SECONDS (default 30): passes, seconds per pass, VPLs per
# pass and relMSE against the scene's reference. One seed, one run.
#   scripts/tree-scenes.sh [SECONDS] [SCENE...]   (about 2 minutes at 30 s)
set -euo pipefail
cd "$(dirname "$0")/.."
wisp=${WISP:-target/release/wisp}
seconds=${1:-30}
shift || true
scenes=("$@")
[[ ${#scenes[@]} -gt 0 ]] || scenes=(cornell-bunny cornell-sphere-1m)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
echo "| scene | configuration | passes | s per pass | VPLs per pass | relMSE |"
echo "| --- | --- | ---: | ---: | ---: | ---: |"
for name in "${scenes[@]}"; do
  scene=scenes/$name
  vpl="--method vpl --glimit 30 --compensate"
  for args in "" "$vpl" "$vpl --gather tree --light-paths 530000"; do
    # shellcheck disable=SC2086
    out=$("$wisp" render "$scene" $args --time "$seconds" --seed 1 --quiet \
          --reference "$scene/reference.exr" --stats "$work/s.json" -o "$work/o.exr" 2>&1)
    relmse=$(grep -oE 'relMSE [0-9.e+-]+' <<< "$out" | head -1 | cut -d' ' -f2)
    python3 - "$work/s.json" "$name" "${args:-default}" "$relmse" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
per_pass = s["phases"]["render"] / max(s["passes"], 1)
print(f"| `{sys.argv[2]}` | {sys.argv[3]} | {s['passes']} | {per_pass:.2f} | "
      f"{s['vpls_per_pass']:.0f} | {sys.argv[4]} |")
PY
  done
done
