# Sourced by scripts/mitsuba-check.sh and scripts/mitsuba-calibration.sh (from the repository
# root): the venv with Mitsuba that scripts/peer.sh sets up (${WISP_PEER_VENV:-~/.cache/wisp-peer/venv},
# mitsuba 3.9.1 and numpy; run scripts/peer.sh --help once to create it), Debian's libLLVM 19
# for the llvm_ad_rgb variant (DRJIT_LIBLLVM_PATH; without it scalar_rgb is used), and the
# release build of wisp at nice 19 (or the binary WISP_BIN names, unbuilt: a long run keeps
# its binary while the tree is rebuilt). Sets `venv` and `wisp`.
venv=${WISP_PEER_VENV:-$HOME/.cache/wisp-peer/venv}
if ! "$venv/bin/python" -c 'import mitsuba, numpy' 2>/dev/null; then
    echo "$(basename "$0"): no venv with mitsuba at $venv (scripts/peer.sh creates it)" >&2
    exit 2
fi
if [[ -z "${DRJIT_LIBLLVM_PATH:-}" ]]; then
    llvm=$({ ldconfig -p 2>/dev/null | grep -E 'libLLVM(\.so\.|-)19' || true; } | head -n1 | sed 's/.*=> //')
    [[ -n "$llvm" ]] && export DRJIT_LIBLLVM_PATH=$llvm
fi
if [[ -n "${WISP_BIN:-}" ]]; then
    wisp=$WISP_BIN
else
    export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-$PWD/target}
    nice -n 19 cargo build --release -q
    wisp=$CARGO_TARGET_DIR/release/wisp
fi
