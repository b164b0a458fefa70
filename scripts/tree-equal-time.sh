#!/usr/bin/env bash
# The light tree at equal time on the Cornell box, for the README's "Performance": the scene's
# default (the compensated bound, full sum, automatic allocation) against --gather tree with
# K = 32 draws per camera sample at 4096 and 16384 light paths, each for SECONDS (default 6),
# relMSE against the reference and passes done. One seed, one run.
#   scripts/tree-equal-time.sh [SECONDS]        (about 20 seconds)
set -euo pipefail
cd "$(dirname "$0")/.."
wisp=${WISP:-target/release/wisp}
seconds=${1:-6}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
scene=scenes/cornell-box
for args in "" "--gather tree --light-paths 4096" "--gather tree --light-paths 16384"; do
  # shellcheck disable=SC2086
  out=$("$wisp" render "$scene" $args --time "$seconds" --seed 1 --quiet \
        --reference "$scene/reference.exr" --stats "$work/s.json" -o "$work/o.exr" 2>&1)
  relmse=$(grep -oE 'relMSE [0-9.e+-]+' <<< "$out" | head -1 | cut -d' ' -f2)
  passes=$(python3 -c "import json; print(json.load(open('$work/s.json'))['passes'])")
  echo "${args:-default (full sum)}: relMSE $relmse, $passes passes"
done
