#!/usr/bin/env bash
# cornell-many-lights at equal time: the default (`pt`, automatic allocation), `pt` with a
# fixed allocation of one sample per pass (--light-paths turns the allocation off) and the
# light tree's VPL passes, each for SECONDS (default 10) on SEEDS seeds (default 3): relMSE
# against the scene's reference and passes, one line per render, for the README's
# "Performance" (the peer script's tree row on this scene runs `pt`, the scene's default).
#   scripts/many-lights-tree.sh [SECONDS] [SEEDS]   (about 90 s at the defaults)
set -euo pipefail
cd "$(dirname "$0")/.."
wisp=${WISP:-target/release/wisp}
seconds=${1:-10}
seeds=${2:-3}
scene=scenes/cornell-many-lights
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
for seed in $(seq 11 $((10 + seeds))); do
  for args in "" "--light-paths 4096" "--method vpl --gather tree --light-paths 4096"; do
    # shellcheck disable=SC2086
    out=$("$wisp" render "$scene" $args --time "$seconds" --seed "$seed" --quiet \
          --reference "$scene/reference.exr" --stats "$work/s.json" -o "$work/o.exr" 2>&1)
    relmse=$(grep -oE 'relMSE [0-9.e+-]+' <<< "$out" | head -1 | cut -d' ' -f2)
    passes=$(python3 -c "import json, sys; print(json.load(open(sys.argv[1]))['passes'])" "$work/s.json")
    echo "seed $seed, ${args:-default}: relMSE $relmse, $passes passes"
  done
done
