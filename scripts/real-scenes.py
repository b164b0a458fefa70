#!/usr/bin/env python3
"""Equal time on the scenes users have: wisp with no options (its automatic method choice),
wisp's path tracer and Mitsuba 3's `path`, each given the same seconds on the same Mitsuba
file, against a long render of wisp's path tracer.

    ~/.cache/wisp-peer/venv/bin/python scripts/real-scenes.py [--scenes bitterli-veach-ajar,...]
        [--seconds 30] [--reference-seconds 240] [--downscale 4] [--out docs/results/real-scenes.md]

Needs the venv of scripts/peer.sh (mitsuba 3.9.1, numpy; DRJIT_LIBLLVM_PATH for llvm_ad_rgb) and
a release build (target/release/wisp, or $WISP). The scenes are Bitterli's files under
../shared/scenes (the living room's scene_v3.xml), rendered at their own resolution divided by
--downscale, through the files' `resx`/`resy` defaults on both sides (one framing). Mitsuba's sample count is calibrated: after a warm-up
that compiles its kernels, renders of growing sample counts until one takes at least nine
tenths of the seconds (that one is scored). The
error is relMSE, `mean((x - r)^2 / (r^2 + 0.01))` over pixels and channels, against the
reference; the reference's own relMSE (estimated from its two half-length renders) is printed
beside it: each figure includes it. The table is printed, and written to --out when given.
"""
import argparse
import json
import os
import platform
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import mitsuba as mi
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
FILES = {
    "bitterli-veach-ajar": "bitterli-veach-ajar/scene.xml",
    "bitterli-veach-bidir": "bitterli-veach-bidir/scene.xml",
    "bitterli-cornell-box": "bitterli-cornell-box/scene.xml",
    "bitterli-living-room": "bitterli-living-room/scene_v3.xml",
}


def load(path):
    bmp = mi.Bitmap(str(path)).convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.Float32, False)
    return np.array(bmp)[..., :3].astype(np.float64)


def own_default(scene, name):
    """The value of the file's `<default name=NAME value=...>` (its film's resolution)."""
    m = re.search(rf'<default\s+name="{name}"\s+value="(\d+)"', scene.read_text())
    if not m:
        sys.exit(f"{scene}: no default {name}")
    return int(m.group(1))


def relmse(x, r):
    return float(np.mean((x - r) ** 2 / (r * r + 0.01)))


def wisp(args, exe, scene, res, out, seconds, extra, seed=0):
    stats = out.with_suffix(".json")
    cmd = [exe, "render", str(scene), "--resolution", res, "--time", str(seconds), "--seed", str(seed),
           "-o", str(out), "--stats", str(stats)] + extra
    t = time.time()
    proc = subprocess.run(cmd, check=True, capture_output=True, text=True)
    wall = time.time() - t
    chosen = [m.group(1) for m in (re.search(r"chose (.*?) by a", l) for l in proc.stderr.splitlines()) if m]
    return load(out), json.loads(stats.read_text()), wall, chosen[0] if chosen else ""


def mitsuba(scene, w, h, seconds, seed):
    def render(spp):
        s = mi.load_file(str(scene), resx=w, resy=h, spp=spp)
        t = time.time()
        img = np.array(mi.render(s, seed=seed, spp=spp), dtype=np.float64)[..., :3]
        return img, time.time() - t
    render(1)  # compiles the kernels
    spp, (img, t) = 4, render(4)
    # A render's time is not proportional to its samples (fixed costs): scale the count by the
    # time left until a render fills at least nine tenths of the seconds.
    while t < 0.9 * seconds:
        spp = max(spp + 1, int(round(spp * seconds / max(t, 1e-3))))
        img, t = render(spp)
    return img, spp, t


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenes", default=",".join(FILES))
    p.add_argument("--seconds", type=float, default=30.0)
    p.add_argument("--reference-seconds", type=float, default=240.0)
    p.add_argument("--downscale", type=int, default=4,
                   help="render at the file's own resolution (its resx/resy defaults) divided by this")
    p.add_argument("--shared", default=str(ROOT.parent / "shared" / "scenes"))
    p.add_argument("--wisp", default=os.environ.get("WISP", str(ROOT / "target" / "release" / "wisp")))
    p.add_argument("--variant", default="llvm_ad_rgb")
    p.add_argument("--out", default=None)
    a = p.parse_args()
    mi.set_variant(a.variant)
    commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                            text=True).stdout.strip()
    rows = []
    with tempfile.TemporaryDirectory(prefix="wisp-real-scenes-") as tmp:
        tmp = Path(tmp)
        for name in a.scenes.split(","):
            scene = Path(a.shared) / FILES[name]
            w, h = (own_default(scene, k) // a.downscale for k in ("resx", "resy"))
            res = f"{w}x{h}"
            half = a.reference_seconds / 2
            r0, _, _, _ = wisp(a, a.wisp, scene, res, tmp / f"{name}-ref0.exr", half, ["--method", "pt"], 1000)
            r1, _, _, _ = wisp(a, a.wisp, scene, res, tmp / f"{name}-ref1.exr", half, ["--method", "pt"], 1001)
            ref = 0.5 * (r0 + r1)
            ref_err = relmse(r0, r1) / 4  # relMSE(A, B) = 2 e_half; the mean of two has e_half / 2
            auto, auto_stats, _, chosen = wisp(a, a.wisp, scene, res, tmp / f"{name}-auto.exr", a.seconds, [])
            pt, _, _, _ = wisp(a, a.wisp, scene, res, tmp / f"{name}-pt.exr", a.seconds, ["--method", "pt"])
            mts, spp, mts_t = mitsuba(scene, w, h, a.seconds, 7)
            row = {
                "scene": f"{name} ({res})",
                "chosen": chosen or auto_stats["method"],
                "auto": relmse(auto, ref),
                "pt": relmse(pt, ref),
                "mitsuba": relmse(mts, ref),
                "mitsuba_spp": spp,
                "mitsuba_seconds": mts_t,
                "reference": ref_err,
                "means": [float(x.mean()) / float(ref.mean()) - 1 for x in (auto, pt, mts)],
            }
            rows.append(row)
            print(json.dumps(row), flush=True)
    lines = [
        "# Equal time on Bitterli's scenes: wisp with no options, wisp pt, Mitsuba 3 path",
        "",
        f"`scripts/real-scenes.py --scenes {a.scenes} --seconds {a.seconds:g} --reference-seconds "
        f"{a.reference_seconds:g} --downscale {a.downscale}` at {commit}, "
        f"{time.strftime('%Y-%m-%d')}, {os.cpu_count()} cores ({platform.machine()}), Mitsuba "
        f"{mi.__version__} {a.variant}. relMSE against wisp pt rendered for {a.reference_seconds:g} s "
        "(two halves; its own relMSE in the last column is part of every figure). Image means "
        "relative to the reference in brackets.",
        "",
        f"| scene (pixels) | wisp's choice | wisp, no options | wisp pt | Mitsuba path (spp) | Mitsuba / wisp | reference |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        m = r["means"]
        lines.append(
            f"| {r['scene']} | {r['chosen']} | {r['auto']:.4f} ({100 * m[0]:+.1f}%) | {r['pt']:.4f} "
            f"({100 * m[1]:+.1f}%) | {r['mitsuba']:.4f} ({r['mitsuba_spp']}, {100 * m[2]:+.1f}%) | "
            f"{r['mitsuba'] / r['auto']:.2f} | {r['reference']:.4f} |")
    text = "\n".join(lines) + "\n"
    print(text)
    if a.out:
        Path(a.out).write_text(text)


if __name__ == "__main__":
    sys.exit(main())
