#!/usr/bin/env bash
# The comparison page in a real browser (issue 14): runs `wisp compare` on the Cornell box
# (pt and vpl, 2 s each), opens its index.html in headless Chromium (Debian's `chromium`,
# installed with apt-get when missing and possible), and checks that
#   - the page loads and shows the reference (the DOM after the scripts ran: data-index 0),
#   - opening it on picture 2 and on picture 2's FLIP layer (#2, #2-f: the fragment calls the
#     same show() as the keys and buttons) changes what is shown, in the DOM and in the pixels
#     of the screenshots (which must differ),
# and writes the screenshots to docs/results/compare-page/ (reference.png, vpl.png, vpl-flip.png).
#   scripts/compare-page-check.sh        (about 20 seconds)
set -euo pipefail
cd "$(dirname "$0")/.."
wisp=${WISP:-target/release/wisp}
if ! command -v chromium > /dev/null; then
  if command -v apt-get > /dev/null && [[ $(id -u) -eq 0 ]]; then
    apt-get install -y chromium > /dev/null
  else
    echo "compare-page-check: chromium is not installed (apt-get install chromium)" >&2
    exit 2
  fi
fi
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
"$wisp" compare scenes/cornell-box --methods pt,vpl --time 2 -o "$work/cmp" > /dev/null
page="$work/cmp/index.html"
[[ -s $page ]] || { echo "no index.html" >&2; exit 1; }
browse() {  # browse FRAGMENT OUT.png: the DOM after load on stdout, a screenshot in OUT.png
  chromium --headless --no-sandbox --disable-gpu --disable-quic --no-first-run \
    --disable-background-networking --disable-component-update --disable-sync \
    --user-data-dir="$work/profile-$RANDOM" --hide-scrollbars --window-size=700,900 \
    --virtual-time-budget=2000 "$@" 2> /dev/null
}
shots=docs/results/compare-page
mkdir -p "$shots"
status=0
for case in "0 reference" "2 vpl" "2-f vpl-flip"; do
  set -- $case
  url="file://$page#$1"
  dom=$(browse --dump-dom "$url")
  browse --screenshot="$work/$2.png" "$url" > /dev/null
  cp "$work/$2.png" "$shots/$2.png"
  index=$(grep -oE 'id="view"[^>]*data-index="[0-9]+"' <<< "$dom" | grep -oE 'data-index="[0-9]+"' | tr -dc 0-9)
  layer=$(grep -oE 'id="view"[^>]*data-layer="[0-9]+"' <<< "$dom" | grep -oE 'data-layer="[0-9]+"' | tr -dc 0-9)
  caption=$(grep -oE '<p id="caption">[^<]*' <<< "$dom" | sed 's/.*>//')
  echo "#$1: shown picture $index, layer $layer, caption \"$caption\""
  want_index=${1%%-*}; want_layer=0; [[ $1 == *-f ]] && want_layer=2
  if [[ $index != "$want_index" || $layer != "$want_layer" ]]; then
    echo "  expected picture $want_index, layer $want_layer" >&2; status=1
  fi
done
python3 - "$shots" <<'PY' || status=1
import sys, zlib, struct, pathlib
def pixels(path):  # decode a PNG (8-bit RGB/RGBA, no interlace) to raw rows
    data = pathlib.Path(path).read_bytes()
    pos, idat, w, h, ct = 8, b"", 0, 0, 0
    while pos < len(data):
        n, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + n]
        if kind == b"IHDR":
            w, h, _, ct = struct.unpack(">IIBB", body[:10])
        elif kind == b"IDAT":
            idat += body
        pos += 12 + n
    return w, h, zlib.decompress(idat)
d = sys.argv[1]
a, b, c = (pixels(f"{d}/{n}.png") for n in ("reference", "vpl", "vpl-flip"))
same_size = a[:2] == b[:2] == c[:2]
print(f"screenshots {a[0]}x{a[1]}: reference vs vpl differ: {a[2] != b[2]}, vpl vs its FLIP layer differ: {b[2] != c[2]}")
sys.exit(0 if same_size and a[2] != b[2] and b[2] != c[2] else 1)
PY
[[ $status -eq 0 ]] && echo "compare-page-check: ok" || echo "compare-page-check: FAILED"
exit $status
