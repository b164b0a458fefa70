#!/usr/bin/env bash
# The README's pictures of Bitterli's scenes: wisp `render FILE` (its default method, pt on
# these) at half the file's resolution with a fixed number of samples per pixel, beside
# Mitsuba 3's render of the same file (the mean of scripts/bitterli-check.sh's cached runs,
# box-filtered to the same size), both written as sRGB PNGs by one routine. Writes the table of
# samples and seconds to docs/results/bitterli-figures.md. About 15 minutes on two cores.
#
#   scripts/bitterli-figures.sh        (after scripts/bitterli-check.sh has cached Mitsuba's runs)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
scenes_dir=${WISP_SCENES:-../shared/scenes}
cache=${BITTERLI_CACHE:-$HOME/.cache/wisp-bitterli}
source scripts/mitsuba-env.sh
out=docs/images/bitterli
mkdir -p "$out"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
# scene directory, wisp's file, width x height (half the file's), spp, Mitsuba's cached runs
table=(
    "bitterli-cornell-box scene.xml 512x512 256 bitterli-cornell-box-64"
    "bitterli-veach-bidir scene.xml 512x512 256 bitterli-veach-bidir-32"
    "bitterli-veach-ajar scene.xml 640x360 512 bitterli-veach-ajar-32"
    "bitterli-living-room scene_v3.xml 640x360 128 bitterli-living-room-16"
)
report=docs/results/bitterli-figures.md
{
echo "# The README's pictures of Bitterli's scenes"
echo
echo "Written by \`scripts/bitterli-figures.sh\` ($(date -u +%Y-%m-%d), wisp $(git rev-parse --short HEAD), $(nproc) cores, at nice 19:"
echo "the seconds are wall-clock time, longer when the machine is busy)."
echo "wisp renders each file with \`wisp render FILE --resolution WxH --passes SPP --samples-per-pass 1\` (its default"
echo "method, the path tracer, on these files); Mitsuba's picture is the mean of its runs at full resolution, box-filtered."
echo
echo "| scene | resolution | wisp samples per pixel | wisp seconds | Mitsuba samples per pixel (full resolution) |"
echo "| --- | --- | --- | --- | --- |"
for row in "${table[@]}"; do
    read -r dir file res spp runs <<< "$row"
    start=$(date +%s.%N)
    nice -n 19 "$wisp" render "$scenes_dir/$dir/$file" --resolution "$res" --passes "$spp" \
        --samples-per-pass 1 --quiet -o "$tmp/$dir.exr" >&2
    end=$(date +%s.%N)
    mspp=$("$venv/bin/python" scripts/bitterli-png.py "$tmp/$dir.exr" "$cache/$runs" \
        "$out/$dir-wisp.png" "$out/$dir-mitsuba.png")
    printf "| %s | %s | %s | %.0f | %s |\n" "$dir" "$res" "$spp" "$(echo "$end - $start" | bc)" "$mspp"
done
} > "$tmp/report.md"
mv "$tmp/report.md" "$report"
cat "$report"
