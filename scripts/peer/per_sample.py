"""Noise per sample and time per sample of wisp against Mitsuba 3 at the same sample count.

    DRJIT_LIBLLVM_PATH=... VENV/bin/python scripts/peer/per_sample.py SCENE_DIR SPP RUNS [WISP ARGS...]

Run with the venv that scripts/peer.sh sets up. Renders SCENE_DIR with Mitsuba's `path` at SPP
samples per pixel RUNS times (seeds 100, 101, ...), then wisp RUNS times with WISP ARGS (which
must make SPP camera samples per pixel, e.g. `--passes 4 --samples-per-pass 16`), and prints
each one's mean relMSE against SCENE_DIR/reference.exr with its standard error, relMSE x spp,
and the median seconds per render. The wisp binary is $WISP (default target/release/wisp).
"""
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import mitsuba as mi  # noqa: E402

mi.set_variant(os.environ.get("WISP_PEER_VARIANT", "llvm_ad_rgb"))
import mitsuba_scene  # noqa: E402
from equal_time import read_exr, relmse  # noqa: E402


def summary(name, values, spp, seconds):
    m = float(np.mean(values))
    se = float(np.std(values, ddof=1) / np.sqrt(len(values)))
    print(f"{name}: spp {spp:g}, relMSE {m:.4e} +- {se:.1e}, relMSE x spp {m * spp:.4f}, "
          f"{float(np.median(seconds)):.3f} s per render")


def main(argv):
    if len(argv) < 3:
        print(__doc__)
        return 2
    scene_dir, spp, runs, wisp_args = argv[0], int(argv[1]), int(argv[2]), argv[3:]
    root = Path(__file__).resolve().parents[2]
    wisp = os.environ.get("WISP", str(root / "target/release/wisp"))
    ref = read_exr(Path(scene_dir) / "reference.exr", mi)
    scene, _ = mitsuba_scene.load(scene_dir, mi)
    mi.render(scene, spp=spp, seed=1)  # compiles the kernels
    errs, secs = [], []
    for r in range(runs):
        t0 = time.perf_counter()
        img = np.array(mi.render(scene, spp=spp, seed=100 + r), dtype=np.float64)
        secs.append(time.perf_counter() - t0)
        errs.append(relmse(img, ref))
    summary("mitsuba path", errs, spp, secs)
    errs, secs, cams = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        out, stats = Path(tmp) / "w.exr", Path(tmp) / "w.json"
        for r in range(runs):
            cmd = [wisp, "render", scene_dir, "--seed", str(100 + r), "-o", str(out),
                   "--stats", str(stats), "--quiet", *wisp_args]
            subprocess.run(cmd, check=True, capture_output=True)
            st = json.loads(stats.read_text())
            secs.append(st["phases"]["render"])
            cams.append(st["rays"]["camera"] / (st["width"] * st["height"]))
            errs.append(relmse(read_exr(out, mi), ref))
    summary("wisp " + " ".join(wisp_args), errs, float(np.mean(cams)), secs)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
