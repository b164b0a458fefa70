#!/usr/bin/env bash
# Equal-time comparison of wisp against Mitsuba 3 (path tracer) on the same machine, in one run.
# Each scene reaches Mitsuba through `wisp export --mitsuba` (--converter python: the earlier
# converter, scripts/peer/mitsuba_scene.py).
#
#   scripts/peer.sh [--scenes cornell-box,cornell-occluded,ajar-door] [--seconds 1,6,30]
#                   [--wisp-args "--method pt"] [more options: scripts/peer.sh --help]
#
# Sets up a venv (${WISP_PEER_VENV:-$HOME/.cache/wisp-peer/venv}) with mitsuba 3.9.1 and numpy,
# makes Mitsuba's llvm_ad_rgb variant work (Debian's libllvm19, DRJIT_LIBLLVM_PATH; installed with
# apt-get when missing and possible, else the scalar_rgb variant, about 3x slower), then runs
# scripts/peer/equal_time.py with the arguments. The wisp binary is $WISP (default
# target/release/wisp, relative to the repository root): build it first (cargo build --release).
# Environment: WISP, WISP_PEER_VENV, WISP_PEER_VARIANT (auto | llvm_ad_rgb | scalar_rgb),
# DRJIT_LIBLLVM_PATH (skips the LLVM lookup), PYTHON (the interpreter the venv is made from).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
venv=${WISP_PEER_VENV:-$HOME/.cache/wisp-peer/venv}
python=${PYTHON:-python3}
say() { echo "[peer.sh] $*" >&2; }

# 1. The venv with mitsuba (3.9.1 when available) and numpy; EXR files are read with mi.Bitmap.
if [[ ! -x "$venv/bin/python" ]]; then
    say "creating the venv $venv"
    mkdir -p "$(dirname "$venv")"
    "$python" -m venv "$venv"
fi
have=$("$venv/bin/python" -c 'import numpy, mitsuba; print(mitsuba.__version__)' 2>/dev/null || true)
if [[ "$have" != "3.9.1" ]]; then
    say "installing mitsuba and numpy into $venv (had: ${have:-none})"
    "$venv/bin/python" -m pip install -q --disable-pip-version-check "mitsuba==3.9.1" numpy \
        || { say "mitsuba 3.9.1 not available: installing the newest mitsuba";
             "$venv/bin/python" -m pip install -q --disable-pip-version-check mitsuba numpy; }
    have=$("$venv/bin/python" -c 'import numpy, mitsuba; print(mitsuba.__version__)')
    say "mitsuba $have"
fi

# 2. LLVM >= 15 for llvm_ad_rgb (Debian's default libLLVM 14 is refused): libLLVM 19.
find_llvm() { { ldconfig -p 2>/dev/null | grep -E 'libLLVM(\.so\.|-)19' || true; } | head -n1 | sed 's/.*=> //'; }
if [[ -z "${DRJIT_LIBLLVM_PATH:-}" && "${WISP_PEER_VARIANT:-auto}" != scalar_* ]]; then
    llvm=$(find_llvm)
    if [[ -z "$llvm" ]] && command -v apt-get >/dev/null && [[ $(id -u) -eq 0 ]]; then
        say "installing libllvm19 (apt-get)"
        if ! apt-get install -y -q libllvm19 >/dev/null 2>&1; then
            apt-get update -q >/dev/null 2>&1 || true
            apt-get install -y -q libllvm19 >/dev/null 2>&1 || say "apt-get install libllvm19 failed"
        fi
        llvm=$(find_llvm)
    fi
    if [[ -n "$llvm" ]]; then
        export DRJIT_LIBLLVM_PATH=$llvm
    else
        say "no libLLVM 19 (not root, no apt-get, or apt failed): llvm_ad_rgb may not work;" \
            "equal_time.py then falls back to scalar_rgb (about 3x slower)"
    fi
fi
[[ -n "${DRJIT_LIBLLVM_PATH:-}" ]] && say "DRJIT_LIBLLVM_PATH=$DRJIT_LIBLLVM_PATH"

# 3. The comparison. Relative WISP paths are taken from the current directory, else the repo root.
exec "$venv/bin/python" "$root/scripts/peer/equal_time.py" "$@"
