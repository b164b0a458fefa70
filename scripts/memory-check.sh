#!/usr/bin/env bash
# The README's memory figures: the predicted peak against the measured one (VmHWM, from
# --stats) for VPL-heavy renders, a large film and the 1.3M-triangle scene, and what the
# prediction refuses (the issue's 200 million light paths with --max-memory 8G, two billion
# without a limit).
#   scripts/memory-check.sh        (about a minute)
set -euo pipefail
cd "$(dirname "$0")/.."
wisp=${WISP:-target/release/wisp}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

case_() {  # case_ SCENE ARGS...: predicted and measured peak
  local scene=$1; shift
  "$wisp" render "scenes/$scene" "$@" --quiet -o "$work/o.exr" --stats "$work/s.json" > /dev/null
  python3 - "$work/s.json" "$scene $*" <<'PY'
import json, sys
s = json.load(open(sys.argv[1])); m = s["memory"]
predicted = m["base"] + m["scene"] + m["film"] + m["vpls"]
peak = s["peak_memory_bytes"]
vpls = m["light_paths_shot"] * m["vpls_per_path"]
per_vpl = f", {(peak - m['base'] - m['scene'] - m['film']) / vpls:.0f} B per shot VPL measured" if vpls else ""
print(f"{sys.argv[2]:78} predicted {predicted / 2**20:7.0f} MiB, peak {peak / 2**20:7.0f} MiB, "
      f"ratio {predicted / peak:.2f}{per_vpl}")
PY
}

case_ cornell-box --method vpl --light-paths 2000000 --passes 1 --resolution 4x4
case_ cornell-box --method wis-step --light-paths 500000 --passes 1 --resolution 4x4
case_ cornell-box --method wis-path --light-paths 1000000 --passes 1 --resolution 4x4
case_ cornell-box --method vpl --light-paths 200000 --oversample 8 --passes 1 --resolution 4x4
case_ cornell-box --method pt --resolution 1024x1024 --samples-per-pass 1 --passes 2
case_ cornell-sphere-1m --method vpl --light-paths 300000 --passes 1 --resolution 4x4
for args in "--light-paths 200000000 --max-memory 8G" "--light-paths 200000000 --max-memory 8G --gather all" \
    "--light-paths 2000000000"; do
  # shellcheck disable=SC2086
  "$wisp" render --method vpl --passes 1 $args -o "$work/x.exr" 2>&1 | sed "s/^/$args: /" || true
done
