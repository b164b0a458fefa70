#!/usr/bin/env bash
# Renders the paper's figure set (diffuse, glossy, caustic, unoccluded, occluded; with and
# without weighting) into figures/ (EXR + PNG each). Run from the repository root after
# `cargo build --release`. About five minutes on two cores.
set -euo pipefail
wisp=${WISP:-target/release/wisp}
out=${1:-figures}
mkdir -p "$out"
r() { name=$1; shift; "$wisp" render "$@" -o "$out/$name.exr" --quiet; }

# Diffuse: corner spikes of plain VPLs at 64 light paths, gone with weighting (paper fig. 4-6).
r diffuse-vpl            scenes/cornell-box --method vpl      --light-paths 64 --passes 1 --glimit 0 --compensate false
r diffuse-vpl-clamped    scenes/cornell-box --method vpl      --light-paths 64 --passes 1 --clamp 0.05 --glimit 0 --compensate false
r diffuse-wis-step       scenes/cornell-box --method wis-step --light-paths 64 --passes 1
r diffuse-wis-path       scenes/cornell-box --method wis-path --light-paths 64 --passes 1 --normalize object
# Glossy (Ns 500): VPLs show highlights only where a VPL sits; weighting spreads them.
r glossy-vpl             scenes/cornell-glossy --method vpl      --light-paths 256 --passes 4 --glimit 0 --compensate false
r glossy-wis-step        scenes/cornell-glossy --method wis-step --light-paths 256 --passes 4
# Caustic: light paths through glass and mirror, the caustic class gathered through Dirac chains.
r caustic-wis-step       scenes/cornell-caustic --method wis-step --light-paths 512 --passes 8
# Unoccluded (nothing missing, paper fig. 7): full-path weighting converges to the path tracer.
r unoccluded-wis-path    scenes/cornell-closed-point --method wis-path --light-paths 1024 --passes 8
# Occluded (paper fig. 9): full-path weighting is too bright where the light is hidden...
r occluded-wis-path      scenes/cornell-occluded --method wis-path --light-paths 1024 --passes 4 --normalize none
# ... and the remedies of section 3.2.
r occluded-wis-path-continue scenes/cornell-occluded --method wis-path --light-paths 1024 --passes 4 --gather-model continue-occluded --normalize object
r occluded-wis-path-object   scenes/cornell-occluded --method wis-path --light-paths 1024 --passes 4 --normalize object
r ajar-door-vpl          scenes/ajar-door --method vpl      --light-paths 1024 --passes 4
r ajar-door-wis-step     scenes/ajar-door --method wis-step --light-paths 1024 --passes 4
r ajar-door-wis-path     scenes/ajar-door --method wis-path --light-paths 1024 --passes 4 --gather-model continue-occluded --normalize object
echo "wrote $out/*.exr and $out/*.png"
