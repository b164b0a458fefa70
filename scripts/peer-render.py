#!/usr/bin/env python3
"""Mitsuba 3 reference render of a Mitsuba 3 XML file, as the file says.

    ~/.cache/wisp-peer/venv/bin/python scripts/peer-render.py SCENE.xml --spp N --seed S --out DIR/run0
    ~/.cache/wisp-peer/venv/bin/python scripts/peer-render.py SCENE.xml --spp N --seeds 0,1,2,3 --out-dir DIR

Writes OUT.exr (the developed hdrfilm: linear RGB float32, the file's reconstruction filter,
no tonemapping, no gamma) and OUT.json (spp, seed, wall seconds, resolution, variant, version).

The scene file is loaded unchanged (integrator, film, filter, sampler type as in the file); only
the sample count and seed are given to mi.render() (the `spp` default of the file is also set to
N so that the sampler agrees). Variant: llvm_ad_rgb by default (what scripts/peer.sh sets up;
needs DRJIT_LIBLLVM_PATH pointing at libLLVM >= 15, found automatically when unset), or
--variant scalar_rgb.

Timing (as scripts/peer/equal_time.py does): `render_seconds` = mi.render() plus the conversion
of its lazy result to a numpy array; `load_seconds` = mi.load_file; `wall_seconds` = both plus
writing the files. With llvm the first render in a process compiles kernels (cached on disk in
~/.drjit afterwards); `--warmup` does an untimed 1-spp render first so render_seconds excludes
compilation for the spp-independent part of it.
"""
import argparse
import glob
import json
import os
import platform
import sys
import time


def find_llvm():
    for pat in ("/lib/x86_64-linux-gnu/libLLVM.so.19*", "/usr/lib/x86_64-linux-gnu/libLLVM.so.19*",
                "/lib/x86_64-linux-gnu/libLLVM-19.so*", "/usr/lib/llvm-19/lib/libLLVM*.so*"):
        hits = sorted(glob.glob(pat))
        if hits:
            return hits[0]
    return None


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scene")
    p.add_argument("--spp", type=int, required=True)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--seeds", default=None, help="comma list: one render per seed, run{i}.exr/json")
    p.add_argument("--out", default=None, help="output path without extension (single seed)")
    p.add_argument("--out-dir", default=None, help="directory for run{i}.exr/json (with --seeds)")
    p.add_argument("--first-index", type=int, default=0, help="index of the first run{i}")
    p.add_argument("--variant", default="llvm_ad_rgb")
    p.add_argument("--warmup", action="store_true")
    a = p.parse_args()

    if a.variant.startswith("llvm") and not os.environ.get("DRJIT_LIBLLVM_PATH"):
        llvm = find_llvm()
        if llvm:
            os.environ["DRJIT_LIBLLVM_PATH"] = llvm

    import numpy as np
    import mitsuba as mi
    import drjit as dr

    mi.set_variant(a.variant)

    if a.seeds is not None:
        seeds = [int(s) for s in a.seeds.split(",") if s.strip()]
        if not a.out_dir:
            p.error("--seeds needs --out-dir")
        os.makedirs(a.out_dir, exist_ok=True)
        outs = [os.path.join(a.out_dir, f"run{a.first_index + i}") for i in range(len(seeds))]
    else:
        seeds = [a.seed]
        if not a.out:
            p.error("--out needed")
        os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
        outs = [a.out]

    scene_path = os.path.abspath(a.scene)
    t0 = time.perf_counter()
    scene = mi.load_file(scene_path, spp=str(a.spp))
    load_s = time.perf_counter() - t0
    sensor = scene.sensors()[0]
    film = sensor.film()
    res = [int(v) for v in film.size()]
    integ = scene.integrator()

    warm_s = None
    if a.warmup:
        t = time.perf_counter()
        np.array(mi.render(scene, spp=1, seed=2**31 - 1), dtype=np.float32)
        warm_s = time.perf_counter() - t

    info_common = {
        "scene": scene_path,
        "spp": a.spp,
        "resolution": res,
        "variant": a.variant,
        "mitsuba_version": mi.__version__,
        "drjit_version": dr.__version__,
        "llvm_version": (".".join(map(str, dr.detail.llvm_version())) if a.variant.startswith("llvm") else None),
        "threads": (dr.thread_count() if a.variant.startswith("llvm") else os.cpu_count()),
        "integrator": integ.class_().name() if hasattr(integ, "class_") else type(integ).__name__,
        "integrator_repr": str(integ),
        "film_repr": str(film),
        "host": platform.node(),
        "nice": os.nice(0),
        "load_seconds": load_s,
        "warmup_1spp_seconds": warm_s,
    }
    for k, (seed, out) in enumerate(zip(seeds, outs)):
        t = time.perf_counter()
        img = mi.render(scene, spp=a.spp, seed=seed)
        arr = np.array(img, dtype=np.float32)
        render_s = time.perf_counter() - t
        if arr.ndim != 3 or arr.shape[2] != 3:
            raise SystemExit(f"unexpected image shape {arr.shape}")
        t2 = time.perf_counter()
        bmp = mi.Bitmap(arr, pixel_format=mi.Bitmap.PixelFormat.RGB)
        bmp.write(out + ".exr")
        write_s = time.perf_counter() - t2
        info = dict(info_common)
        info.update({
            "seed": seed,
            "render_seconds": render_s,
            "seconds_per_spp": render_s / a.spp,
            "write_seconds": write_s,
            "wall_seconds": render_s + write_s + (load_s if k == 0 else 0.0),
            "first_render_in_process": k == 0 and not a.warmup,
            "mean_rgb": [float(x) for x in arr.reshape(-1, 3).astype(np.float64).mean(0)],
            "nonfinite_pixels": int((~np.isfinite(arr)).any(axis=2).sum()),
        })
        with open(out + ".json", "w") as f:
            json.dump(info, f, indent=2)
        print(f"{out}: seed {seed} spp {a.spp} {res[0]}x{res[1]} render {render_s:.2f} s "
              f"mean {info['mean_rgb']}", flush=True)


if __name__ == "__main__":
    main()
