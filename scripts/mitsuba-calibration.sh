#!/usr/bin/env bash
# Calibration of scripts/mitsuba-check.py, and the confirmatory runs of the two closed boxes.
# Writes docs/results/mitsuba-calibration.md:
#
# 1. Confirmatory runs: cornell-closed-point and cornell-closed, wisp against Mitsuba with fresh
#    seeds (--seed-offset 500: Mitsuba 500-531, wisp 1500-1531) and 32 runs of 128 samples per
#    pixel per side, with the t of 32 x 32 blocks printed (where a difference would be).
# 2. Self-checks: each renderer against itself with disjoint seeds (--self): the null holds, so
#    their p values must look uniform and the verdicts agree. On the closed boxes from the
#    confirmatory runs (16 runs against 16), and on the three noisiest scenes (seeds 0-7 against
#    8-15; wisp adds 1000). One also estimates, by simulating the null (--sims 200), how many
#    independent tests the overlapping block tests are worth.
# 3. A planted local bias: a Mitsuba self-check with side B's runs scaled by 1.01 in a 16 x 16
#    patch, which the block test must find (on the low-noise closed box, and on a noisy scene,
#    where 1% is far below what 8 runs can see: a 16 x 16 patch there has a standard error of
#    about 4%; also with 20%).
#
#   scripts/mitsuba-calibration.sh [SPP]   (default 128; renders reuse the runs cached by
#                                          scripts/mitsuba-check.sh)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
spp=${1:-128}
source scripts/mitsuba-env.sh
cache=${MITSUBA_CHECK_CACHE:-$HOME/.cache/wisp-mitsuba-check}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
out=$tmp/report.md
n=0
run() {  # run TITLE SCENE ARGS...: one mitsuba-check.py report, appended, its JSON kept
    local title=$1 s=$2
    shift 2
    n=$((n + 1))
    [[ -d $tmp/$s ]] || "$wisp" export "scenes/$s" --mitsuba "$tmp/$s" > /dev/null
    nice -n 19 "$venv/bin/python" scripts/mitsuba-check.py "$tmp/$s/scene.xml" --wisp "$wisp" \
        --spp "$spp" --cache "$cache" --title "$title" --json "$tmp/$n.json" -o "$tmp/part.md" "$@" || true
    cat "$tmp/part.md" >> "$out"
    echo >> "$out"
}
{
    echo "# Calibration of mitsuba-check, and the closed boxes again"
    echo
    echo "Written by \`scripts/mitsuba-calibration.sh $spp\` ($(date -u +%Y-%m-%d), wisp $(git rev-parse --short HEAD))."
    echo "The tests are those of \`scripts/mitsuba-check.py\` (its docstring says why they are calibrated);"
    echo "each section is one report judged on its own (Holm over its four tests at 0.01)."
    echo
    echo "## Confirmatory runs of the closed boxes (fresh seeds, 32 runs per side)"
    echo
} > "$out"
run "cornell-closed-point, 32 runs, seeds 500+" cornell-closed-point --runs 32 --seed-offset 500 --tmap 32
run "cornell-closed, 32 runs, seeds 500+" cornell-closed --runs 32 --seed-offset 500 --tmap 32
confirm_last=$n
{
    echo "## Self-checks (a renderer against itself, disjoint seeds)"
    echo
} >> "$out"
# The closed boxes first (their runs are the confirmatory ones), the noisy scenes in the order
# scripts/mitsuba-check.sh renders their seeds 0-7.
for s in cornell-closed-point cornell-closed; do
    for r in mitsuba wisp; do
        run "self-check $r, $s, 16 runs, seeds +500" "$s" --self "$r" --runs 16 --seed-offset 500
    done
done
for s in cornell-occluded cornell-many-lights ajar-door; do
    for r in mitsuba wisp; do
        sims=()
        [[ $s == cornell-occluded && $r == mitsuba ]] && sims=(--sims 200)
        run "self-check $r, $s" "$s" --self "$r" --runs 8 "${sims[@]}"
    done
done
self_last=$n
{
    echo "## Planted bias (Mitsuba against itself, side B x 1.01 or 1.2 in a 16 x 16 patch)"
    echo
} >> "$out"
run "planted 1%, cornell-closed-point, 16 runs" cornell-closed-point --self mitsuba --runs 16 --seed-offset 500 --plant 100,100,16,1.01
run "planted 1%, cornell-closed-point, 8 runs" cornell-closed-point --self mitsuba --runs 8 --seed-offset 500 --plant 100,100,16,1.01
run "planted 1%, cornell-occluded, 8 runs" cornell-occluded --self mitsuba --runs 8 --seed-offset 0 --plant 100,100,16,1.01
run "planted 20%, cornell-occluded, 8 runs" cornell-occluded --self mitsuba --runs 8 --seed-offset 0 --plant 100,100,16,1.2
# The self-checks' p values together: under the null each is uniform on (0, 1).
nice -n 19 "$venv/bin/python" - "$out" "$confirm_last" "$self_last" "$n" "$tmp" <<'EOF'
import json, sys
import numpy as np
out, c, s, n, tmp = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4]), sys.argv[5]
def load(i):
    return json.load(open(f"{tmp}/{i}.json"))
lines = ["## Summary", "", "| report | p: R mean, G mean, B mean, blocks | verdict (Holm, 0.01) |", "| --- | --- | --- |"]
means, blocks = [], []
for i in range(1, n + 1):
    part = load(i)
    ps = [t["p"] for t in part["tests"]]
    m = len(ps)
    order = np.argsort(ps)
    adj, run = np.empty(m), 0.0
    for rank, j in enumerate(order):
        run = max(run, min(1.0, (m - rank) * ps[j]))
        adj[j] = run
    verdict = "DIFFER" if (adj < 0.01).any() else "agree"
    lines.append(f"| {part['title']} | {', '.join(f'{p:.3g}' for p in ps)} | {verdict} |")
    if c < i <= s:
        means += ps[:3]
        blocks.append(ps[3])
means = np.sort(means)
k = len(means)
ks = max(np.max(np.arange(1, k + 1) / k - means), np.max(means - np.arange(k) / k))
lines += ["", f"The {k} mean p values of the {s - c} self-checks, sorted: "
          + ", ".join(f"{p:.2f}" for p in means) + f" (uniform on (0, 1) if calibrated: mean {means.mean():.2f}, "
          f"expected 0.5; share below 0.1 {np.mean(means < 0.1):.2f}; Kolmogorov-Smirnov distance {ks:.2f}, "
          f"the 5% critical value for {k} values is about {1.36 / np.sqrt(k):.2f}; the three channels of one "
          "check are correlated, so fewer are independent). Their block p values (Sidak over all m "
          "block tests, which are worth fewer independent ones, so these lean towards 1): " + ", ".join(f"{p:.3g}" for p in sorted(blocks)) + "."]
open(out, "a").write("\n".join(lines) + "\n")
EOF
sed -e "s|$tmp/\([a-z0-9.-]*\)/scene.xml|wisp export scenes/\1 --mitsuba DIR; DIR/scene.xml|" "$out" > docs/results/mitsuba-calibration.md
cat docs/results/mitsuba-calibration.md
