#!/usr/bin/env python3
"""Equal-time comparison of wisp against Mitsuba 3 (`path`, same scene, same machine, one run).

Run it through `scripts/peer.sh`, which sets up the venv (mitsuba, numpy) and LLVM. For each
scene:

(a) agreement: Mitsuba at --check-spp (256) against the mean of the scene's reference.exr, per
    channel; a warning when a channel is off by more than 1%.
(b) for each T in --seconds: Mitsuba's seconds per spp are calibrated (warmed-up renders at 8 and
    32 spp, a + b spp fitted), spp = round((T - a) / b) (at least 1); a full warm-up render at that
    spp compiles its kernels (the first render at a given spp compiles; if it missed T by more
    than 5%, spp is rescaled by its time once and warmed up again), then the timed render
    (`mi.render()` plus the conversion to numpy). Then `wisp render SCENE --time T` (with the
    extra --wisp-args of each configuration; a time alone is not cut short by the scene's pass
    count), whose actual render seconds come from its stats.json (`phases.render`; the process
    wall time is recorded too). Both relMSEs are
    computed here, the same way, from the EXR images:
        relMSE = mean over pixels and channels of (x - r)^2 / (r^2 + 0.01).

Every run uses its own seed (Mitsuba and wisp; --seed-base fixes them). Both renderers use all
cores. Output: a Markdown table per scene, then `key=value` lines (prefix `peer.`).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import math
import os
import shlex
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent.parent
sys.path.insert(0, str(HERE))

import mitsuba_scene  # noqa: E402

CHECK_TOLERANCE = 0.01


def log(*a):
    print(*a, file=sys.stderr, flush=True)


def parse_list(s, conv):
    return [conv(x) for x in s.split(",") if x.strip()]


def probe_llvm(python):
    """Whether `llvm_ad_rgb` works, tried in a child process (a missing LLVM must not take this
    process down). Returns (ok, message)."""
    code = (
        "import mitsuba as mi; mi.set_variant('llvm_ad_rgb'); import drjit as dr; "
        "x = dr.arange(mi.Float, 8) * 2; dr.eval(x); "
        "print('.'.join(map(str, dr.detail.llvm_version())))"
    )
    try:
        r = subprocess.run([python, "-c", code], capture_output=True, text=True, timeout=120)
    except Exception as e:  # noqa: BLE001
        return False, str(e)
    if r.returncode == 0 and r.stdout.strip():
        return True, r.stdout.strip().splitlines()[-1]
    return False, (r.stderr.strip().splitlines() or ["exit %d" % r.returncode])[-1]


def relmse(x, r):
    import numpy as np

    return float(np.mean((x - r) ** 2 / (r * r + 0.01)))


def read_exr(path, mi):
    import numpy as np

    b = mi.Bitmap(str(path))
    if b.pixel_format() != mi.Bitmap.PixelFormat.RGB or b.component_format() != mi.Struct.Type.Float32:
        b = b.convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.Float32, srgb_gamma=False)
    return np.array(b, dtype=np.float64)


def fmt(x, digits=3):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "n/a"
    return f"{x:.{digits}e}"


class Mitsuba:
    def __init__(self, mi, dr, scene, seeds):
        self.mi, self.dr, self.scene, self.seeds = mi, dr, scene, seeds

    def render(self, spp):
        """Timed render: mi.render() plus the conversion to numpy (the render is lazy)."""
        import numpy as np

        seed = next(self.seeds)
        t0 = time.perf_counter()
        img = self.mi.render(self.scene, spp=int(spp), seed=seed)
        arr = np.array(img, dtype=np.float32)
        dt = time.perf_counter() - t0
        return arr.astype(np.float64), dt, seed

    def calibrate(self, budget):
        """Fit t(spp) = a + b spp from warmed-up renders at 8 and 32 spp. Returns (a, b)."""
        lo, hi = 8, 32
        self.render(lo)  # compiles
        self.render(hi)  # compiles
        t_lo, t_hi = [], []
        start = time.perf_counter()
        while True:
            t_lo.append(self.render(lo)[1])
            t_hi.append(self.render(hi)[1])
            if time.perf_counter() - start >= budget or len(t_hi) >= 20:
                break
        tl, th = sorted(t_lo)[len(t_lo) // 2], sorted(t_hi)[len(t_hi) // 2]
        b = max((th - tl) / (hi - lo), 1e-9)
        a = max(tl - lo * b, 0.0)
        if th <= tl:  # noise: fall back to a pure per-spp rate
            a, b = 0.0, th / hi
        return a, b


def load_exported(wisp, scene_dir, mi, phong):
    """The scene as `wisp export --mitsuba` writes it, loaded by Mitsuba: (scene, Converted)."""
    import tempfile

    with tempfile.TemporaryDirectory(prefix="wisp-peer-export-") as tmp:
        r = subprocess.run([str(wisp), "export", str(scene_dir), "--mitsuba", tmp],
                           capture_output=True, text=True)
        if r.returncode != 0:
            raise mitsuba_scene.SceneError(f"wisp export: {r.stderr.strip()}")
        warnings = [line.split("warning: ", 1)[1] for line in r.stderr.splitlines()
                    if "warning: " in line]
        if warnings and phong == "refuse":
            raise mitsuba_scene.SceneError("approximate export: " + "; ".join(warnings))
        scene = mi.load_file(str(Path(tmp) / "scene.xml"))
    width, height = (int(v) for v in scene.sensors()[0].film().crop_size())
    triangles = sum(int(shape.face_count()) for shape in scene.shapes())
    conv = mitsuba_scene.Converted(scene=None, width=width, height=height, exact=not warnings,
                                   warnings=warnings, triangles=triangles, name=scene_dir.name)
    return scene, conv


def run_wisp(wisp, scene_dir, T, extra, seed, out_dir, tag):
    out = out_dir / f"wisp-{tag}.exr"
    stats = out_dir / f"wisp-{tag}.json"
    cmd = [str(wisp), "render", str(scene_dir), "--time", repr(float(T)), "-o", str(out),
           "--stats", str(stats), "--quiet"]
    given = lambda opt: any(a == opt or a.startswith(opt + "=") for a in extra)  # noqa: E731
    if not given("--seed"):
        cmd += ["--seed", str(seed)]
    cmd += extra
    t0 = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    res = {"cmd": cmd, "wall": wall, "ok": r.returncode == 0, "exr": out, "stderr": r.stderr}
    if r.returncode != 0:
        log(f"wisp failed ({r.returncode}): {shlex.join(cmd)}\n{r.stderr.strip()}")
        return res
    st = json.loads(stats.read_text())
    res.update(
        seconds=float(st["phases"]["render"]),
        passes=st.get("passes"),
        method=st.get("method"),
        threads=st.get("threads"),
        seed=st.get("seed"),
    )
    return res


def main(argv):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--scenes", default="cornell-box,cornell-occluded,ajar-door",
                   help="comma-separated scene names (under scenes/) or scene directories")
    p.add_argument("--seconds", default="1,6,30", help="comma-separated time budgets T")
    p.add_argument("--wisp-args", action="append", default=None, metavar="ARGS",
                   help="extra wisp arguments (one string, shell-split); repeat the option for "
                        "several wisp configurations, each run at every T (default: none)")
    p.add_argument("--wisp", default=os.environ.get("WISP", "target/release/wisp"),
                   help="wisp binary ($WISP; relative paths: to the current directory, else to "
                        "the repository root)")
    p.add_argument("--variant", default=os.environ.get("WISP_PEER_VARIANT", "auto"),
                   help="Mitsuba variant: auto (llvm_ad_rgb if it works, else scalar_rgb), or a "
                        "name ($WISP_PEER_VARIANT)")
    p.add_argument("--check-spp", type=int, default=256, help="spp of the agreement check (0: skip)")
    p.add_argument("--no-check", action="store_true", help="skip the agreement check")
    p.add_argument("--no-compare", action="store_true", help="only the agreement check")
    p.add_argument("--calibration-seconds", type=float, default=None,
                   help="time spent on calibration renders per T (default: min(3, 0.2 T) + 0.5)")
    p.add_argument("--no-full-warmup", action="store_true",
                   help="skip the warm-up render at the timed spp (the timed render then "
                        "includes compiling its kernels, about 0.1-0.3 s)")
    p.add_argument("--phong", choices=["approx", "refuse"], default="approx",
                   help="modified Phong materials: approximate with a warning, or skip the scene")
    p.add_argument("--converter", choices=["export", "python"], default="export",
                   help="how a wisp scene becomes Mitsuba's: `wisp export --mitsuba` (default; "
                        "validated by scripts/mitsuba-check.sh) or this directory's "
                        "mitsuba_scene.py (the converter of the earlier runs)")
    p.add_argument("--seed-base", type=int, default=None,
                   help="first seed (default: from the clock); each render gets the next one")
    p.add_argument("--out", default=None,
                   help="directory for images and stats (default: $TMPDIR/wisp-peer/run-<time>)")
    a = p.parse_args(argv)

    wisp_configs = a.wisp_args if a.wisp_args is not None else [""]
    wisp_configs = [(s, shlex.split(s)) for s in wisp_configs]
    seconds = parse_list(a.seconds, float)
    scenes = parse_list(a.scenes, str)

    wisp = Path(a.wisp)
    if not wisp.is_absolute() and not wisp.exists():
        wisp = REPO / wisp
    if not a.no_compare and not wisp.exists():
        log(f"error: no wisp binary at {wisp} (build it, or set WISP)")
        return 2
    wisp = wisp.resolve()

    variant, llvm_msg = a.variant, ""
    if variant == "auto":
        ok, llvm_msg = probe_llvm(sys.executable)
        if ok:
            variant = "llvm_ad_rgb"
        else:
            variant = "scalar_rgb"
            log(f"note: llvm_ad_rgb does not work ({llvm_msg}); using scalar_rgb (about 3x slower)."
                " Install libllvm19 and set DRJIT_LIBLLVM_PATH (scripts/peer.sh does).")
    import drjit as dr
    import mitsuba as mi
    import numpy as np

    mi.set_variant(variant)
    if variant.startswith("llvm"):
        llvm_msg = ".".join(map(str, dr.detail.llvm_version()))
        mi_threads = dr.thread_count()
    else:
        mi_threads = os.cpu_count()

    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    out_dir = Path(a.out) if a.out else Path(os.environ.get("TMPDIR", "/tmp")) / "wisp-peer" / f"run-{stamp}"
    out_dir.mkdir(parents=True, exist_ok=True)
    seed_base = a.seed_base if a.seed_base is not None else (int(time.time()) % 1_000_000) * 100

    def seed_gen(start):
        s = start
        while True:
            yield s
            s += 1

    mi_seeds = seed_gen(seed_base)
    wisp_seeds = seed_gen(seed_base)

    kv = []

    def put(k, v):
        kv.append(f"peer.{k}={v}")

    wisp_version = ""
    if wisp.exists():
        try:
            wisp_version = subprocess.run([str(wisp), "--version"], capture_output=True,
                                          text=True).stdout.strip()
        except OSError:
            pass
    put("mitsuba_version", mi.__version__)
    put("mitsuba_variant", variant)
    if variant.startswith("llvm"):
        put("drjit_llvm", llvm_msg)
    put("mitsuba_threads", mi_threads)
    put("cpus", os.cpu_count())
    put("wisp", wisp)
    put("wisp_version", json.dumps(wisp_version))
    put("seed_base", seed_base)
    put("out_dir", out_dir)
    for i, (s, _) in enumerate(wisp_configs):
        put(f"wisp_config.{i}.args", json.dumps(s))

    print(f"# wisp vs Mitsuba {mi.__version__} ({variant}"
          + (f", LLVM {llvm_msg}" if variant.startswith("llvm") else "")
          + f"), equal time; {os.cpu_count()} cores, Mitsuba {mi_threads} threads, wisp its "
          "default (all cores)")
    print(f"# wisp: {wisp} {wisp_version}; output in {out_dir}; seed base {seed_base}")
    print()
    sys.stdout.flush()

    status = 0
    for name in scenes:
        scene_dir = Path(name)
        if not (scene_dir / "scene.toml").exists():
            scene_dir = REPO / "scenes" / name
        scene_dir = scene_dir.resolve()
        sname = name.strip("/").replace("/", "_")
        ref_path = scene_dir / "reference.exr"
        if not ref_path.exists():
            log(f"{name}: no reference.exr in {scene_dir}: skipped")
            status = 1
            continue
        try:
            t0 = time.perf_counter()
            if a.converter == "export":
                scene, conv = load_exported(wisp, scene_dir, mi, a.phong)
            else:
                scene, conv = mitsuba_scene.load(scene_dir, mi, a.phong)
            load_s = time.perf_counter() - t0
        except (mitsuba_scene.SceneError, OSError, KeyError) as e:
            log(f"{name}: cannot convert: {e}: skipped")
            status = 1
            continue
        for w in conv.warnings:
            log(f"warning: {name}: {w}")
        ref = read_exr(ref_path, mi)
        if ref.shape[:2] != (conv.height, conv.width):
            log(f"{name}: reference is {ref.shape[1]}x{ref.shape[0]}, scene {conv.width}x"
                f"{conv.height}: skipped")
            status = 1
            continue
        ref_mean = ref.reshape(-1, 3).mean(0)
        put(f"{sname}.exact", str(conv.exact).lower())
        put(f"{sname}.triangles", conv.triangles)
        put(f"{sname}.mitsuba_load_s", f"{load_s:.4f}")
        put(f"{sname}.reference_mean", ",".join(f"{x:.6g}" for x in ref_mean))
        mit = Mitsuba(mi, dr, scene, mi_seeds)

        print(f"## {name} ({conv.width}x{conv.height}, {conv.triangles} triangles"
              + ("" if conv.exact else "; APPROXIMATE conversion: " + "; ".join(conv.warnings))
              + ")")
        print()
        if a.check_spp > 0 and not a.no_check:
            # Eight independent renders of check_spp / 8 spp (seeds differ), averaged: the same
            # estimator as one render at check_spp, with a standard error of the mean from their
            # spread.
            chunks = 8 if a.check_spp >= 8 else 1
            parts = [mit.render(a.check_spp // chunks) for _ in range(chunks)]
            img = sum(q[0] for q in parts) / chunks
            dt = sum(q[1] for q in parts)
            means = np.array([q[0].reshape(-1, 3).mean(0) for q in parts])
            m = img.reshape(-1, 3).mean(0)
            se = (means.std(0, ddof=1) / math.sqrt(chunks) if chunks > 1
                  else np.full(3, float("nan")))
            se_pct = 100 * se / ref_mean
            check_spp = chunks * (a.check_spp // chunks)
            ratio = m / ref_mean
            worst = float(np.max(np.abs(ratio - 1.0)))
            ok = worst <= CHECK_TOLERANCE
            mi.Bitmap(img.astype(np.float32)).write(str(out_dir / f"mitsuba-{sname}-check.exr"))
            print(f"Agreement check: Mitsuba {check_spp} spp ({chunks} renders) mean "
                  f"({m[0]:.5f}, {m[1]:.5f}, {m[2]:.5f}) vs reference "
                  f"({ref_mean[0]:.5f}, {ref_mean[1]:.5f}, {ref_mean[2]:.5f}): ratio "
                  f"({ratio[0]:.4f}, {ratio[1]:.4f}, {ratio[2]:.4f}) +- ({se_pct[0]:.2f}, "
                  f"{se_pct[1]:.2f}, {se_pct[2]:.2f})% (standard error), worst {100 * worst:.2f}%"
                  f"{'' if ok else '  WARNING: off by more than 1%'}; relMSE {relmse(img, ref):.3e}")
            print()
            if not ok:
                log(f"WARNING: {name}: Mitsuba's mean is off the reference by {100 * worst:.2f}%")
            put(f"{sname}.check.spp", check_spp)
            put(f"{sname}.check.seconds", f"{dt:.4f}")
            put(f"{sname}.check.mitsuba_mean", ",".join(f"{x:.6g}" for x in m))
            put(f"{sname}.check.ratio", ",".join(f"{x:.5f}" for x in ratio))
            put(f"{sname}.check.worst_pct", f"{100 * worst:.3f}")
            put(f"{sname}.check.se_pct", ",".join(f"{x:.3f}" for x in se_pct))
            put(f"{sname}.check.ok", str(ok).lower())
            put(f"{sname}.check.relmse", f"{relmse(img, ref):.4e}")
        if a.no_compare:
            continue

        rows = []
        for T in seconds:
            budget = a.calibration_seconds
            if budget is None:
                budget = min(3.0, 0.2 * T) + 0.5
            ca, cb = mit.calibrate(budget)
            spp = max(1, int(round((T - ca) / cb)))
            warm = None
            spp_first = spp
            if not a.no_full_warmup:
                wimg, wdt, _ = mit.render(spp)
                warm = (relmse(wimg, ref), wdt)
                # Small calibration renders can mispredict (load, per-call overhead): when the
                # warm-up at spp missed T by more than 5%, rescale spp once and warm that up.
                if abs(wdt - T) > 0.05 * T:
                    spp = max(1, int(round(spp * max(T - ca, 1e-3) / max(wdt - ca, 1e-3))))
                    if spp != spp_first:
                        wimg, wdt, _ = mit.render(spp)
                        warm = (relmse(wimg, ref), wdt)
            img, m_s, m_seed = mit.render(spp)
            m_rel = relmse(img, ref)
            tag = f"{sname}-t{T:g}"
            mi.Bitmap(img.astype(np.float32)).write(str(out_dir / f"mitsuba-{tag}.exr"))
            key = f"{sname}.t{T:g}"
            put(f"{key}.mitsuba_overhead_s", f"{ca:.4f}")
            put(f"{key}.mitsuba_s_per_spp", f"{cb:.6f}")
            put(f"{key}.mitsuba_spp_calibrated", spp_first)
            put(f"{key}.mitsuba_spp", spp)
            put(f"{key}.mitsuba_seed", m_seed)
            put(f"{key}.mitsuba_s", f"{m_s:.4f}")
            put(f"{key}.mitsuba_relmse", f"{m_rel:.4e}")
            put(f"{key}.mitsuba_relmse_x_s", f"{m_rel * m_s:.4e}")
            if warm:
                put(f"{key}.mitsuba_warmup_relmse", f"{warm[0]:.4e}")
                put(f"{key}.mitsuba_warmup_s", f"{warm[1]:.4f}")
            for ci, (cs, cargs) in enumerate(wisp_configs):
                wtag = tag + (f"-c{ci}" if len(wisp_configs) > 1 else "")
                w = run_wisp(wisp, scene_dir, T, cargs, next(wisp_seeds), out_dir, wtag)
                ck = key + (f".c{ci}" if len(wisp_configs) > 1 else "")
                w_rel = w_s = None
                if w["ok"]:
                    wimg = read_exr(w["exr"], mi)
                    if wimg.shape != ref.shape:
                        log(f"{name}: wisp image {wimg.shape} vs reference {ref.shape}")
                    else:
                        w_rel = relmse(wimg, ref)
                    w_s = w["seconds"]
                    put(f"{ck}.wisp_method", w["method"])
                    put(f"{ck}.wisp_passes", w["passes"])
                    put(f"{ck}.wisp_threads", w["threads"])
                    put(f"{ck}.wisp_seed", w["seed"])
                    put(f"{ck}.wisp_s", f"{w_s:.4f}")
                else:
                    status = 1
                put(f"{ck}.wisp_wall_s", f"{w['wall']:.4f}")
                put(f"{ck}.wisp_cmd", json.dumps(shlex.join(w["cmd"])))
                put(f"{ck}.wisp_relmse", fmt(w_rel, 4))
                put(f"{ck}.wisp_relmse_x_s", fmt(w_rel * w_s if w_rel is not None else None, 4))
                ratio = m_rel / w_rel if w_rel else None
                eff = (m_rel * m_s) / (w_rel * w_s) if w_rel else None
                put(f"{ck}.ratio", fmt(ratio, 4) if ratio is None else f"{ratio:.4f}")
                put(f"{ck}.ratio_x_s", fmt(eff, 4) if eff is None else f"{eff:.4f}")
                # wisp ends within about half a pass of T; far earlier means a pass limit.
                pass_s = w_s / max(w.get("passes") or 1, 1) if w_s is not None else 0.0
                if w_s is not None and w_s < T - pass_s:
                    log(f"warning: {name}: wisp stopped after {w_s:.2f} s < T = {T:g} s "
                        f"({w.get('passes')} passes): --passes in --wisp-args?")
                rows.append((T, spp, m_s, m_rel, cs, w, w_s, w_rel, ratio, eff))
                sys.stdout.flush()

        multi = len(wisp_configs) > 1
        head = ["T (s)", "Mitsuba spp", "Mitsuba s", "Mitsuba relMSE", "Mitsuba relMSE x s"]
        head += ["wisp args"] if multi else []
        head += ["wisp method", "wisp passes", "wisp s", "wisp wall s", "wisp relMSE",
                 "wisp relMSE x s", "ratio", "ratio x s"]
        print("| " + " | ".join(head) + " |")
        print("|" + "|".join(" ---: " for _ in head) + "|")
        for T, spp, m_s, m_rel, cs, w, w_s, w_rel, ratio, eff in rows:
            cells = [f"{T:g}", str(spp), f"{m_s:.2f}", fmt(m_rel), fmt(m_rel * m_s)]
            cells += [f"`{cs}`" if cs else "(default)"] if multi else []
            cells += [
                str(w.get("method", "failed")),
                str(w.get("passes", "")),
                f"{w_s:.2f}" if w_s is not None else "n/a",
                f"{w['wall']:.2f}",
                fmt(w_rel),
                fmt(w_rel * w_s if w_rel is not None else None),
                f"{ratio:.2f}" if ratio else "n/a",
                f"{eff:.2f}" if eff else "n/a",
            ]
            print("| " + " | ".join(cells) + " |")
        print()
        print("ratio = Mitsuba relMSE / wisp relMSE at the same requested T (> 1: wisp wins); "
              "ratio x s = the same for relMSE x actual seconds (wisp ends within about half a "
              "pass of T). Seconds: Mitsuba mi.render() + numpy after warm-up; wisp stats.json "
              "phases.render.")
        print()
        sys.stdout.flush()

    print("```")
    for line in kv:
        print(line)
    print("```")
    return status


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
