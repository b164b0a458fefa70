#!/usr/bin/env bash
# Checks wisp's Mitsuba 3 reader against Mitsuba 3 itself: renders Mitsuba XML scenes with
# Mitsuba (`path`) and with `wisp render --method pt`, and compares their means per channel and
# their pixels within the two renders' noise (scripts/mitsuba-check.py says how). The scenes:
# scenes/mitsuba-hand (written by hand: a PLY mesh, a rectangle light, a sphere) and, exported
# by `wisp export --mitsuba`, the shipped scenes SCENE... (default: every scene under scenes/
# but the modified-Phong ones, which Mitsuba has no equivalent of; the report lists what it
# leaves out); and, as a negative control that must be told apart, Mitsuba's mitsuba-hand
# against wisp's render of it with the block's reflectance 0.6 made 0.62. Writes
# docs/mitsuba-check.md; exit status 1 if a scene disagrees or the control does not.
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
venv=${WISP_PEER_VENV:-$HOME/.cache/wisp-peer/venv}
if ! "$venv/bin/python" -c 'import mitsuba, numpy' 2>/dev/null; then
    echo "mitsuba-check: no venv with mitsuba at $venv (scripts/peer.sh creates it)" >&2
    exit 2
fi
if [[ -z "${DRJIT_LIBLLVM_PATH:-}" ]]; then
    llvm=$({ ldconfig -p 2>/dev/null | grep -E 'libLLVM(\.so\.|-)19' || true; } | head -n1 | sed 's/.*=> //')
    [[ -n "$llvm" ]] && export DRJIT_LIBLLVM_PATH=$llvm
fi
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-$root/target}
nice -n 19 cargo build --release -q
wisp=$CARGO_TARGET_DIR/release/wisp
tmp=$(mktemp -d)
trap 'rm -rf "$tmp" scenes/mitsuba-hand/.control.xml' EXIT
out=$tmp/report.md
{
    echo "# wisp against Mitsuba 3 on Mitsuba XML scenes"
    echo
    echo "Written by \`scripts/mitsuba-check.sh $runs $spp\` ($(date -u +%Y-%m-%d), wisp $(git rev-parse --short HEAD))."
    echo "Each scene is rendered by Mitsuba from the XML file and by \`wisp render FILE --method pt\`;"
    echo "z is the difference of the means in units of its standard error (from the spread of the"
    echo "independent runs); per pixel, Welch's t of the two mean images (see scripts/mitsuba-check.py)."
    echo "The last section is a negative control (wisp renders the scene with one reflectance"
    echo "changed by 0.02): there the check must say DIFFER."
    echo
} > "$out"
status=0
check() {
    local scene=$1 title=$2
    shift 2
    nice -n 19 "$venv/bin/python" scripts/mitsuba-check.py "$scene" --wisp "$wisp" --runs "$runs" \
        --spp "$spp" --title "$title" -o "$tmp/part.md" "$@"
}
append() { cat "$tmp/part.md" >> "$out"; echo >> "$out"; }
check scenes/mitsuba-hand/scene.xml "mitsuba-hand (written by hand)" || status=1
append
for s in "${scenes[@]}"; do
    "$wisp" export "scenes/$s" --mitsuba "$tmp/$s" > /dev/null
    check "$tmp/$s/scene.xml" "$s (exported by wisp export --mitsuba)" || status=1
    append
done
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
sed -e "s|$tmp/\([a-z0-9.-]*\)/scene.xml|wisp export scenes/\1 --mitsuba DIR; DIR/scene.xml|" "$out" > docs/mitsuba-check.md
cat docs/mitsuba-check.md
exit $status
