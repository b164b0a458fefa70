#!/usr/bin/env bash
# wisp against Mitsuba 3 on Benedikt Bitterli's public test scenes, each file as it is: Mitsuba
# renders RUNS runs of its table's samples per pixel (scripts/peer-render.py, cached in
# ${BITTERLI_CACHE:-~/.cache/wisp-bitterli}), wisp `render FILE --method pt` RUNS runs of WSPP
# (default: the table's),
# and scripts/mitsuba-check.py tests whether the expected images are equal (means per channel,
# blocks of 8 to 64 pixels with both sides' block variances from their runs, since the rooms'
# caustics from hidden emitters are heavy-tailed enough that a few runs can all miss them in a
# block; Holm over the whole report at family-wise level 0.01). The living
# room: both render scene_v3.xml (its Mitsuba 0.5 scene.xml, which wisp also reads, gives the
# plant pot a roughdiffuse that the Mitsuba 3 file replaces by a diffuse). Writes
# docs/bitterli-check.md; exit status 1 if a scene differs.
#
#   scripts/bitterli-check.sh [RUNS] [WSPP]     (default 4 runs, wisp at Mitsuba's samples:
#                                              about 15 minutes for wisp on two cores, an
#                                              hour for Mitsuba's runs)
#
# The scenes come from ${WISP_SCENES:-../shared/scenes}; Mitsuba from the venv scripts/peer.sh
# sets up. Everything runs at nice 19.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
runs=${1:-4}
wspp_all=${2:-}
scenes_dir=${WISP_SCENES:-../shared/scenes}
cache=${BITTERLI_CACHE:-$HOME/.cache/wisp-bitterli}
source scripts/mitsuba-env.sh
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
out=docs/bitterli-check.md
# scene directory, Mitsuba's file, wisp's file, samples per pixel per run: Mitsuba's, wisp's
table=(
    "bitterli-veach-ajar scene.xml scene.xml 32 32"
    "bitterli-veach-bidir scene.xml scene.xml 32 32"
    "bitterli-living-room scene_v3.xml scene_v3.xml 16 16"
    "bitterli-cornell-box scene.xml scene.xml 64 64"
)
{
    echo "# wisp against Mitsuba 3 on Bitterli's scenes"
    echo
    echo "Written by \`scripts/bitterli-check.sh $runs${wspp_all:+ $wspp_all}\` ($(date -u +%Y-%m-%d), wisp $(git rev-parse --short HEAD), $(nproc) cores)."
    echo "Each scene file is rendered as it is, at its own resolution, by Mitsuba 3 \`path\` (scripts/peer-render.py)"
    echo "and by \`wisp render FILE --method pt\`; scripts/mitsuba-check.py says how the tests are made and calibrated."
    echo
} > "$tmp/report.md"
jsons=()
n=0
for row in "${table[@]}"; do
    read -r dir mfile wfile mspp wspp <<< "$row"
    wspp=${wspp_all:-$wspp}
    n=$((n + 1))
    mdir=$cache/$dir-$mspp
    have=$(ls "$mdir"/run*.exr 2>/dev/null | wc -l)
    if [[ $have -lt $runs ]]; then
        seeds=$(seq -s, 0 $((runs - 1)))
        nice -n 19 "$venv/bin/python" scripts/peer-render.py "$scenes_dir/$dir/$mfile" --spp "$mspp" \
            --seeds "$seeds" --out-dir "$mdir" --warmup
    fi
    nice -n 19 "$venv/bin/python" scripts/mitsuba-check.py "$scenes_dir/$dir/$mfile" \
        --wisp-scene "$scenes_dir/$dir/$wfile" --wisp "$wisp" --runs "$runs" --wisp-spp "$wspp" \
        --mitsuba-runs "$mdir" --cache "$cache/wisp" --title "$dir" --json "$tmp/$n.json" \
        --block-variance runs \
        -o "$tmp/part.md" || true
    jsons+=("$tmp/$n.json")
    cat "$tmp/part.md" >> "$tmp/report.md"
    echo >> "$tmp/report.md"
done
status=0
"$venv/bin/python" scripts/mitsuba-check.py family "$tmp/part.md" "${jsons[@]}" || status=1
cat "$tmp/part.md" >> "$tmp/report.md"
sed -e "s|$scenes_dir/||g" "$tmp/report.md" > "$out"
cat "$out"
exit $status
