#!/usr/bin/env bash
# Checks wisp's Mitsuba 3 reader against Mitsuba 3 itself: renders Mitsuba XML scenes with
# Mitsuba (`path`) and with `wisp render --method pt`, and tests whether their expected images
# are equal: the means per channel and blocks of 8 to 64 pixels, each with a p value
# (scripts/mitsuba-check.py says how and why they are calibrated), all the tests of the report
# judged together by Holm's procedure at family-wise level 0.01. The scenes:
# scenes/mitsuba-hand (written by hand: a PLY mesh, a rectangle light, a sphere) and, exported
# by `wisp export --mitsuba`, the shipped scenes SCENE... (default: every scene under scenes/
# but the modified-Phong ones, which Mitsuba has no equivalent of; the report lists what it
# leaves out); and, as a negative control that must be told apart, Mitsuba's mitsuba-hand
# against wisp's render of it with the block's reflectance 0.6 made 0.62 (judged on its own, Holm
# over its four tests at 0.01). Writes docs/results/mitsuba-check.md; exit status 1 if a scene disagrees
# or the control does not. Runs are cached in ${MITSUBA_CHECK_CACHE:-~/.cache/wisp-mitsuba-check}
# (keyed by the scene's files, the wisp binary or Mitsuba's version, samples and seed), which
# scripts/mitsuba-calibration.sh reuses.
#
#   scripts/mitsuba-check.sh [RUNS] [SPP] [SCENE...]   (defaults 8 runs of 256 samples per
#                                                      pixel; a minute or two per scene)
#
# Mitsuba comes from the venv scripts/peer.sh sets up (${WISP_PEER_VENV:-~/.cache/wisp-peer/venv},
# mitsuba 3.9.1 and numpy; run scripts/peer.sh --help once to create it). The llvm_ad_rgb
# variant needs Debian's libLLVM 19 (DRJIT_LIBLLVM_PATH); without it scalar_rgb is used.
# Everything runs at nice 19: the machine is shared.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
runs=${1:-8}
spp=${2:-256}
shift 2 || shift $#
scenes=("$@")
if [[ ${#scenes[@]} -eq 0 ]]; then
    scenes=(cornell-box cornell-empty cornell-occluded cornell-closed cornell-closed-point
            cornell-caustic cornell-bunny cornell-many-lights cornell-sphere-1m ajar-door
            furnace furnace-0.9)
fi
source scripts/mitsuba-env.sh
tmp=$(mktemp -d)
trap 'rm -rf "$tmp" scenes/mitsuba-hand/.control.xml' EXIT
out=$tmp/report.md
{
    echo "# wisp against Mitsuba 3 on Mitsuba XML scenes"
    echo
    echo "Written by \`scripts/mitsuba-check.sh $runs $spp\` ($(date -u +%Y-%m-%d), wisp $(git rev-parse --short HEAD))."
    echo "Each scene is rendered by Mitsuba from the XML file and by \`wisp render FILE --method pt\`;"
    echo "Means: Welch's t of the run means per channel, Welch-Satterthwaite degrees of freedom, p from"
    echo "Student's t. Blocks: the same for the block means of blocks of 8 to 64 pixels (variances from the"
    echo "runs' per-pixel variances), the smallest p corrected for the number of blocks (Sidak). The section"
    echo "'Verdicts' judges all the tests together (Holm, family-wise level 0.01); see"
    echo "scripts/mitsuba-check.py. The last section is a negative control (wisp renders the scene with"
    echo "one reflectance changed by 0.02), judged on its own: there the check must say DIFFER."
    echo
} > "$out"
status=0
cache=${MITSUBA_CHECK_CACHE:-$HOME/.cache/wisp-mitsuba-check}
n=0
jsons=()
check() {
    local scene=$1 title=$2
    shift 2
    n=$((n + 1))
    nice -n 19 "$venv/bin/python" scripts/mitsuba-check.py "$scene" --wisp "$wisp" --runs "$runs" \
        --spp "$spp" --title "$title" --cache "$cache" --json "$tmp/$n.json" -o "$tmp/part.md" "$@"
}
append() { cat "$tmp/part.md" >> "$out"; echo >> "$out"; }
# A scene's own verdict (exit status) is not the report's: the family step below decides.
check scenes/mitsuba-hand/scene.xml "mitsuba-hand (written by hand)" || true
jsons+=("$tmp/$n.json")
append
for s in "${scenes[@]}"; do
    "$wisp" export "scenes/$s" --mitsuba "$tmp/$s" > /dev/null
    check "$tmp/$s/scene.xml" "$s (exported by wisp export --mitsuba)" || true
    jsons+=("$tmp/$n.json")
    append
done
"$venv/bin/python" scripts/mitsuba-check.py family "$tmp/part.md" "${jsons[@]}" || status=1
append
{
    echo "Not compared: cornell-glossy and cornell-glossy-50 (modified Phong, which Mitsuba has no"
    echo "equivalent of: the exporter approximates it, with a warning), and the stiff set under"
    echo "scenes/stiff/ (numerical-stability cases, checked by tests/stiff.rs)."
    echo
} >> "$out"
sed 's/<float name="reflectance" value="0.6"\/>/<float name="reflectance" value="0.62"\/>/' \
    scenes/mitsuba-hand/scene.xml > scenes/mitsuba-hand/.control.xml
grep -q 'value="0.62"' scenes/mitsuba-hand/.control.xml
if check scenes/mitsuba-hand/scene.xml "negative control: the block's reflectance 0.62 for wisp" \
    --wisp-scene scenes/mitsuba-hand/.control.xml; then
    echo "mitsuba-check: the negative control was not detected" >&2
    status=1
fi
rm -f scenes/mitsuba-hand/.control.xml
append
# Temporary paths say nothing to a reader: name the exports by their scenes.
sed -e "s|$tmp/\([a-z0-9.-]*\)/scene.xml|wisp export scenes/\1 --mitsuba DIR; DIR/scene.xml|" "$out" > docs/results/mitsuba-check.md
cat docs/results/mitsuba-check.md
exit $status
