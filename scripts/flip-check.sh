#!/usr/bin/env bash
# wisp's HDR-FLIP against NVIDIA's reference implementation, flip-evaluator (PyPI), on six
# HDR pairs: two cornell-box renders at 128 x 128 (2 against 32 passes), short renders of
# cornell-box (pt, and the spiky 64-light-path VPL sum) and ajar-door against their shipped
# references, and a synthetic reference with a bright emitter against a noisy, shifted test
# and against one with 1% noise alone. Prints a Markdown table (the output
# is committed as docs/results/flip-check.md) and checks that `render --reference` reports the same
# mean as `wisp flip`.
#   scripts/flip-check.sh        (about a minute after the build; installs flip-evaluator and
#                                 numpy into a venv on first use: FLIP_VENV, default
#                                 ~/.cache/wisp-flip/venv)
set -euo pipefail
cd "$(dirname "$0")/.."
wisp=${WISP:-target/release/wisp}
venv=${FLIP_VENV:-$HOME/.cache/wisp-flip/venv}
if [ ! -x "$venv/bin/python" ] || ! "$venv/bin/python" -c "import flip_evaluator, numpy" 2>/dev/null; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet flip-evaluator numpy
fi
py="nice -n 19 $venv/bin/python"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

render() {  # render OUT SCENE ARGS...
  local out=$1 scene=$2; shift 2
  nice -n 19 "$wisp" render "scenes/$scene" "$@" --seed 3 --quiet -o "$work/$out" > "$work/$out.log"
}
render box-32.exr cornell-box --method pt --passes 32 --resolution 128x128
render box-2.exr cornell-box --method pt --passes 2 --resolution 128x128
render box-pt.exr cornell-box --method pt --passes 4 --reference scenes/cornell-box/reference.exr
render box-vpl.exr cornell-box --method vpl --light-paths 64 --passes 1 --reference scenes/cornell-box/reference.exr
render door.exr ajar-door --method vpl --passes 2 --reference scenes/ajar-door/reference.exr
$py scripts/flip-check.py synthetic "$work/synth-ref.exr" "$work/synth-test.exr" "$work/synth-fine.exr"

echo "HDR-FLIP at FLIP's default 67.02 pixels per degree, mean over pixels:"
echo
$py scripts/flip-check.py compare "$wisp" \
  "cornell-box 128x128, pt 2 against 32 passes" "$work/box-32.exr" "$work/box-2.exr" \
  "cornell-box, pt 4 passes against its reference" scenes/cornell-box/reference.exr "$work/box-pt.exr" \
  "cornell-box, vpl 64 light paths 1 pass against its reference" scenes/cornell-box/reference.exr "$work/box-vpl.exr" \
  "ajar-door, vpl 2 passes against its reference" scenes/ajar-door/reference.exr "$work/door.exr" \
  "synthetic 160x120, emitter, noise, shifted edge" "$work/synth-ref.exr" "$work/synth-test.exr" \
  "synthetic 160x120, 1% noise" "$work/synth-ref.exr" "$work/synth-fine.exr"
echo
# The render's own report (printed to 4 decimals, recorded in full in OUT.report.json) is the
# value `wisp flip` prints for the same files.
for out in box-pt box-vpl door; do
  ref=scenes/cornell-box/reference.exr
  [ "$out" = door ] && ref=scenes/ajar-door/reference.exr
  reported=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['flip']['mean'])" "$work/$out.report.json")
  flipped=$("$wisp" flip "$ref" "$work/$out.exr" | sed -n 's/^mean_flip=//p')
  python3 - "$out" "$reported" "$flipped" <<'PY'
import sys
name, reported, flipped = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
assert abs(reported - flipped) <= 5e-7, (name, reported, flipped)
print(f"render --reference {name}: report.json mean {reported:.6f}, wisp flip {flipped:.6f}: same")
PY
done
