#!/usr/bin/env bash
# Next-event estimation through the light tree over the emitters against picking them by power
# (--light-selection tree|power): relMSE against the scene's reference after the same wall time,
# over RUNS seeds, on the 1,000-light ceiling (`cornell-many-lights`, where `auto` takes the
# tree) and on the Cornell box's two light triangles (where `auto` keeps power). Prints one line
# per configuration (mean relMSE, its standard error, passes) and their ratios, for the README.
#   scripts/light-selection.sh [SECONDS] [RUNS]        (defaults 10 s, 3 runs: about 3 minutes)
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-10}
runs=${2:-3}
wisp=${WISP:-target/release/wisp}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
echo "# scripts/light-selection.sh $seconds $runs ($(date -u +%Y-%m-%d), wisp $(git rev-parse --short HEAD))"
for scene in cornell-many-lights cornell-box; do
  for method in pt vpl; do
    for sel in power tree; do
      for seed in $(seq 1 "$runs"); do
        "$wisp" render "scenes/$scene" --method "$method" --light-selection "$sel" --time "$seconds" \
          --seed "$seed" --quiet --reference "scenes/$scene/reference.exr" -o "$work/o.exr" \
          | grep -oE '[0-9]+ passes in|relMSE [0-9.e+-]+' | tr '\n' ' ' | sed 's/ passes in//; s/relMSE //'
        echo
      done > "$work/$scene-$method-$sel.txt"
    done
    python3 - "$work" "$scene" "$method" <<'PY'
import math, sys
work, scene, method = sys.argv[1:]
res = {}
for sel in ("power", "tree"):
    rows = [l.split() for l in open(f"{work}/{scene}-{method}-{sel}.txt") if l.strip()]
    e = [float(r[1]) for r in rows]
    p = [int(r[0]) for r in rows]
    m = sum(e) / len(e)
    se = math.sqrt(sum((x - m) ** 2 for x in e) / (len(e) - 1) / len(e)) if len(e) > 1 else float("nan")
    res[sel] = m
    print(f"{scene:20} {method:4} {sel:6} relMSE {m:.3e} +- {se:.1e}  passes {sum(p) / len(p):.1f}")
print(f"{scene:20} {method:4} power / tree relMSE {res['power'] / res['tree']:.2f}")
PY
  done
done
