#!/usr/bin/env bash
# The consistent hybrid where mass is missing, for the README's "Spike remedies": on ajar-door at
# full resolution, wis-step, wis-hybrid (the scene's resampling, --oversample 64, for both) and
# the scene's default (the compensated bound) at 60 s, each image mean against the reference's
# (luminance) and relMSE, for each of three seeds (one seed's image mean moves by a few percent).
#   scripts/hybrid-convergence.sh [SECONDS] [SEEDS]        (about 9 minutes)
set -euo pipefail
cd "$(dirname "$0")/.."
wisp=${WISP:-target/release/wisp}
seconds=${1:-60}
seeds=${2:-1 2 3}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
scene=scenes/ajar-door
ref=$(python3 -c "import json; m=json.load(open('$scene/reference.json'))['mean']; print(*m)")
for seed in $seeds; do
for method in wis-step wis-hybrid default; do
  args=(--method "$method" --oversample 64)
  [[ "$method" == default ]] && args=()
  out=$("$wisp" render "$scene" "${args[@]}" --time "$seconds" --seed "$seed" \
        --quiet --reference "$scene/reference.exr" --stats "$work/s.json" -o "$work/o.exr" 2>&1)
  relmse=$(grep -oE 'relMSE [0-9.e+-]+' <<< "$out" | head -1 | cut -d' ' -f2)
  python3 - "$work/s.json" "$method" "$relmse" "$seed" $ref <<'PY'
import json, sys
path, method, relmse, seed, *ref = sys.argv[1:]
s = json.load(open(path))
lum = lambda v: 0.2126 * float(v[0]) + 0.7152 * float(v[1]) + 0.0722 * float(v[2])
err = (lum(s["image_mean"]) / lum(ref) - 1) * 100
warned = any("too bright" in w for w in s["warnings"])
print(f"seed {seed} {method:10} {s['passes']:4} passes: image mean {err:+.1f}%, relMSE {relmse}, "
      f"missing-mass warning: {'yes' if warned else 'no'}")
PY
done
done
