#!/usr/bin/env python3
"""Render one Mitsuba 3 XML file with Mitsuba 3 (`path`) and with `wisp render --method pt`, and
compare them within their noise (run by scripts/mitsuba-check.sh, which sets up the venv).

Each renderer makes K independent runs of S samples per pixel (different seeds). From the runs:

- per channel, the image mean of each renderer, its standard error (the spread of the K run
  means), and the difference in units of the combined standard error (z) and relative;
- per pixel and channel, Welch's t of the two mean images (variances from the runs), summarised
  by the number of |t| > 3, the mean of t^2 and the largest |t|; each is compared with its
  values when the 2K run images are relabelled at random (a permutation test: exact under the
  hypothesis that both renderers draw their images from one distribution, with no assumption
  about the pixels' distributions; Student's t, which assumes normal run means, is printed for
  scale only).

Prints a Markdown report (and writes it with -o).
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def t_tail(t: float, nu: float) -> float:
    """P(|T| > t) for Student's t with nu degrees of freedom: I_{nu/(nu+t^2)}(nu/2, 1/2)."""
    x = nu / (nu + t * t)
    return betainc(nu / 2.0, 0.5, x)


def betainc(a: float, b: float, x: float) -> float:
    """Regularised incomplete beta I_x(a, b) (continued fraction, Numerical Recipes 6.4)."""
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    ln = math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b) + a * math.log(x) + b * math.log1p(-x)
    front = math.exp(ln)
    if x < (a + 1.0) / (a + b + 2.0):
        return front * _cf(a, b, x) / a
    return 1.0 - front * _cf(b, a, 1.0 - x) / b


def _cf(a, b, x):
    tiny = 1e-300
    c, d = 1.0, 1.0 - (a + b) * x / (a + 1.0)
    d = 1.0 / (d if abs(d) > tiny else tiny)
    h = d
    for m in range(1, 300):
        m2 = 2 * m
        for num in (m * (b - m) * x / ((a + m2 - 1) * (a + m2)),
                    -(a + m) * (a + b + m) * x / ((a + m2) * (a + m2 + 1))):
            d = 1.0 + num * d
            d = 1.0 / (d if abs(d) > tiny else tiny)
            c = 1.0 + num / c
            c = c if abs(c) > tiny else tiny
            h *= d * c
        if abs(d * c - 1.0) < 1e-12:
            break
    return h


def read_exr(mi, path):
    return np.array(mi.Bitmap(str(path)).convert(mi.Bitmap.PixelFormat.RGB,
                                                   mi.Struct.Type.Float32, False))[..., :3].astype(np.float64)


def main(argv):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("scene", help="a Mitsuba 3 XML file")
    p.add_argument("--wisp", default="target/release/wisp")
    p.add_argument("--runs", type=int, default=8)
    p.add_argument("--spp", type=int, default=64, help="samples per pixel of each run")
    p.add_argument("--variant", default=os.environ.get("WISP_PEER_VARIANT", "llvm_ad_rgb"))
    p.add_argument("--title", default=None)
    p.add_argument("--permutations", type=int, default=199)
    p.add_argument("--seed-offset", type=int, default=0, help="first run's seed (for a repeat)")
    p.add_argument("--wisp-scene", help="render this file with wisp instead (a negative control)")
    p.add_argument("-o", "--output")
    a = p.parse_args(argv)

    import mitsuba as mi

    try:
        mi.set_variant(a.variant)
    except Exception as e:  # no LLVM: the scalar variant renders the same, slower
        print(f"variant {a.variant} unavailable ({e}); using scalar_rgb", file=sys.stderr)
        a.variant = "scalar_rgb"
        mi.set_variant(a.variant)
    scene = mi.load_file(a.scene)
    runs_m, runs_w = [], []
    t0 = time.time()
    for i in range(a.runs):
        runs_m.append(np.array(mi.render(scene, seed=a.seed_offset + i, spp=a.spp), dtype=np.float64)[..., :3])
    t_m = time.time() - t0
    t0 = time.time()
    with tempfile.TemporaryDirectory(prefix="wisp-mitsuba-check-") as tmp:
        for i in range(a.runs):
            out = Path(tmp) / f"w{i}.exr"
            subprocess.run([a.wisp, "render", a.wisp_scene or a.scene, "--method", "pt", "--passes", str(a.spp),
                            "--samples-per-pass", "1", "--seed", str(1000 + a.seed_offset + i), "--quiet",
                            "-o", str(out)], check=True, stdout=subprocess.DEVNULL)
            runs_w.append(read_exr(mi, out))
    t_w = time.time() - t0
    M, W = np.stack(runs_m), np.stack(runs_w)
    if M.shape != W.shape:
        sys.exit(f"image sizes differ: Mitsuba {M.shape[1:]}, wisp {W.shape[1:]}")
    k = a.runs
    lines = []
    say = lines.append
    title = a.title or Path(a.scene).parent.name
    h, w = M.shape[1:3]
    say(f"### {title}: {a.scene}" + (f" (wisp: {a.wisp_scene})" if a.wisp_scene else ""))
    say("")
    say(f"{w} x {h} pixels; {k} independent runs of {a.spp} samples per pixel each; Mitsuba "
        f"{mi.__version__} `{a.variant}` `path` ({t_m:.0f} s), wisp `pt` ({t_w:.0f} s).")
    say("")
    say("| channel | Mitsuba mean | wisp mean | wisp / Mitsuba - 1 | combined s.e. (relative) | z |")
    say("| --- | --- | --- | --- | --- | --- |")
    zs = []
    for c, name in enumerate("RGB"):
        mm, mw = M[:, :, :, c].mean(axis=(1, 2)), W[:, :, :, c].mean(axis=(1, 2))
        se = math.sqrt(mm.var(ddof=1) / k + mw.var(ddof=1) / k)
        d = mw.mean() - mm.mean()
        z = d / se if se > 0 else float("inf") * np.sign(d)
        zs.append(z)
        say(f"| {name} | {mm.mean():.6f} | {mw.mean():.6f} | {d / mm.mean():+.4%} | "
            f"{se / mm.mean():.4%} | {z:+.2f} |")
    say("")
    # Per pixel: Welch's t of the two mean images. Its null distribution is taken from the data
    # themselves: under "both renderers draw their images from one distribution" the 2K run
    # images are exchangeable, so relabelling them at random gives exact reference values for
    # any statistic of the t field (Student's t alone is too light-tailed or too heavy for
    # pixels whose 'spp'-sample means are still skewed, e.g. next to the light).
    X = np.concatenate([M, W])
    rng = np.random.default_rng(12345)

    def t_field(a, b):
        va, vb = a.var(axis=0, ddof=1) / k, b.var(axis=0, ddof=1) / k
        s2 = va + vb
        ok = s2 > 0
        t = (b.mean(axis=0) - a.mean(axis=0))[ok] / np.sqrt(s2[ok])
        return t, va[ok], vb[ok], ok

    def statistics(t):
        at = np.abs(t)
        return {
            "|t| > 3": float(np.count_nonzero(at > 3.0)),
            "mean t^2": float(np.mean(t * t)),
            "max |t|": float(at.max()),
        }

    t, vm, vw, ok = t_field(M, W)
    observed = statistics(t)
    n = t.size
    perms = []
    for _ in range(a.permutations):
        order = rng.permutation(2 * k)
        tp, *_ = t_field(X[order[:k]], X[order[k:]])
        perms.append(statistics(tp))
    # Student's t with Welch's degrees of freedom, for scale only.
    s2 = vm + vw
    nu = np.clip(s2**2 / np.maximum((vm**2 + vw**2) / (k - 1), 1e-300), k - 1, 2 * (k - 1))
    keys, counts = np.unique(np.round(nu * 20) / 20, return_counts=True)
    student = sum(t_tail(3.0, float(key)) * c for key, c in zip(keys, counts))
    say(f"Per pixel ({n} pixel channels with any variance; {ok.size - n} black in both), "
        f"Welch's t of the mean images against {a.permutations} random relabellings of the "
        f"{2 * k} runs (p: the share of relabellings at least as extreme):")
    say("")
    say("| statistic | observed | relabelled: mean (min to max) | p |")
    say("| --- | --- | --- | --- |")
    pmin = 1.0
    for key, value in observed.items():
        ref = np.array([q[key] for q in perms])
        p_value = (1 + np.count_nonzero(ref >= value)) / (1 + len(ref))
        pmin = min(pmin, p_value)
        fmt = (lambda x: f"{x:.0f}") if key.startswith("|t|") else (lambda x: f"{x:.4f}")
        say(f"| {key.replace('|', chr(92) + '|')} | {fmt(value)} | {fmt(ref.mean())} ({fmt(ref.min())} to {fmt(ref.max())}) "
            f"| {p_value:.3f} |")
    say("")
    say(f"(Student's t would expect {student:.0f} channels beyond |t| = 3.)")
    ok_means = all(abs(z) < 3.0 for z in zs)
    ok_pixels = pmin > 0.01
    say("")
    say(f"Verdict: means {'agree' if ok_means else 'DIFFER'} (criterion: |z| < 3 in every channel); "
        f"pixels {'agree' if ok_pixels else 'DIFFER'} (criterion: every relabelling p above 0.01).")
    report = "\n".join(lines) + "\n"
    print(report)
    if a.output:
        Path(a.output).write_text(report)
    return 0 if ok_means and ok_pixels else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
