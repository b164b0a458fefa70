#!/usr/bin/env python3
"""Render one Mitsuba 3 XML file with Mitsuba 3 (`path`) and with `wisp render --method pt`, and
test whether their expected images are equal (run by scripts/mitsuba-check.sh, which sets up the
venv). numpy only.

Each side makes K independent runs of S samples per pixel (different seeds; Mitsuba seed
offset+i, wisp seed 1000+offset+i). Two tests, each with a p value:

- Means, per channel: the image mean of every run gives K values per side; Welch's t of the two
  sides with the Welch-Satterthwaite degrees of freedom, and its two-sided p from Student's t.
  A run mean averages 10^5 pixels of S samples each, so it is normal to a very good
  approximation (the CLT) and Welch's test is then close to exact, whatever the two renderers'
  noise is (it allows different variances). With K = 8 the degrees of freedom are about 14, so
  |t| > 3 has probability about 1% per channel, not 0.27%: a threshold on |t| is not a calibrated
  criterion, a p value is.

- Blocks (local differences): the image is cut into square blocks of 8, 16, 32 and 64 pixels,
  each grid also shifted by half a block in x, in y and in both (so a patch of any position lies
  mostly inside some block). For each block and channel, the difference of the two sides' block
  means over its standard error, the error from the per-pixel variances of the runs summed over
  the block (pixels are independent within a run: Mitsuba's `independent` sampler and wisp's
  per-pixel scrambled Sobol points, box filters), with Welch-Satterthwaite degrees of freedom
  from those per-pixel variances; p from Student's t. A block mean averages 64 to 4096 pixels of
  S samples, so again the CLT makes it close to normal, and the summed variance has hundreds of
  degrees of freedom where the noise is spread over the block (the Satterthwaite formula falls
  to about 2(K-1) where one pixel's noise dominates, so a firefly is not mistaken for a
  difference). A splatting filter (Mitsuba's tent and gaussian) spreads one sample over
  several pixels, so within a run neighbouring pixels are correlated and the summed per-pixel
  variances underestimate a block's (by the design factor the report prints, about 2, and far
  more where one firefly is spread over a dozen pixels): for such a side the block variance is
  the variance of its runs' block means, with K - 1 degrees of freedom (the runs are
  independent whatever the filter). wisp samples its filter, so its pixels are independent.
  Pixels without noise (an emitter seen directly) get a floor of 1e-5 relative
  standard error, so float rounding there is no difference. The scene's block p corrects the smallest block p for the number m of block
  tests: p = 1 - (1 - p_min)^m (Sidak; valid for these two-sided tests of correlated normal
  statistics, and barely less conservative than Bonferroni). It is not much too conservative
  although the blocks overlap and the channels are correlated: at p ~ 1/m normal statistics
  with correlation below 1 exceed their thresholds nearly independently. --sims N measures how
  much:
  null simulations with the data's own per-pixel channel covariances (each pixel's difference
  redrawn as a Gaussian mix of its runs' residuals), whose smallest p are Beta(1, m_eff) for
  m_eff independent tests; on cornell-occluded m_eff came out at about 60% of m
  (docs/results/mitsuba-calibration.md), so the correction errs on the safe side, by less than a factor 2.

  This replaces a per-pixel Welch's t summarised over the whole image (count of |t| > 3, mean
  t^2, max |t|) and calibrated by relabelling the 2K runs. Relabelling is exact only if both
  renderers' runs have one distribution; with different samplers (Sobol and roulette in wisp,
  independent samples in Mitsuba) they do not, and with K = 8 the null distribution of a
  per-pixel t depends on the shape (skewness, tails) of that pixel's noise: summed over 10^5
  pixels, a per-pixel error of a few percent in the tail probability becomes a significant
  excess, so no resampling with K = 8 calibrates such a sum (a bootstrap of the runs has the
  same problem: its t distributions at K = 8 are not the true ones). Block means remove the
  dependence on shape instead, and a sum over all pixels dilutes a local bias by the ratio of
  the areas, where a block of the bias's size sees it whole.

Calibration is shown, not assumed: --self RENDERER compares a renderer with itself (side A seeds
offset..offset+K-1, side B the next K seeds), where the null holds by construction, and --plant
X,Y,SIZE,FACTOR scales a patch of side B's runs, a known local bias that must be found
(scripts/mitsuba-calibration.sh; docs/results/mitsuba-calibration.md).

Verdicts: alone, a report's four tests (three channels and the blocks) are judged by Holm's
procedure at family-wise level 0.01. scripts/mitsuba-check.sh instead runs `mitsuba-check.py
family` over the JSON of every scene (--json), Holm over all the tests of the report (four per
scene) at family-wise level 0.01: if wisp and Mitsuba agree on every scene, the report says
DIFFER somewhere with probability at most 1%.

Runs are cached (--cache DIR) by renderer, the scene's files, the wisp binary or the Mitsuba
version, the samples per pixel and the seed, so a self-check or a repeat renders only what is new.
Prints a Markdown report (and writes it with -o).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ALPHA = 0.01
SCALES = (8, 16, 32, 64)
FLOOR = 1e-5  # relative standard error assumed at least, per pixel, in the block test


def t_tail(t, nu):
    """P(|T| > |t|) for Student's t with nu degrees of freedom (arrays): I_{nu/(nu+t^2)}(nu/2, 1/2)."""
    t, nu = np.broadcast_arrays(np.asarray(t, dtype=np.float64), np.asarray(nu, dtype=np.float64))
    x = nu / (nu + t * t)
    return betainc(nu / 2.0, np.full_like(nu, 0.5), x)


def betainc(a, b, x):
    """Regularised incomplete beta I_x(a, b), elementwise (continued fraction, Numerical Recipes
    6.4; the direct branch for small x keeps tiny tails accurate)."""
    a, b, x = (np.asarray(v, dtype=np.float64) for v in np.broadcast_arrays(a, b, x))
    shape = a.shape
    a, b, x = a.ravel(), b.ravel(), x.ravel()
    out = np.where(x >= 1.0, 1.0, 0.0)
    inner = (x > 0.0) & (x < 1.0)
    if inner.any():
        a_, b_, x_ = a[inner], b[inner], x[inner]
        lg = np.vectorize(math.lgamma)
        ln = lg(a_ + b_) - lg(a_) - lg(b_) + a_ * np.log(x_) + b_ * np.log1p(-x_)
        swap = x_ >= (a_ + 1.0) / (a_ + b_ + 2.0)
        aa, bb, xx = np.where(swap, b_, a_), np.where(swap, a_, b_), np.where(swap, 1.0 - x_, x_)
        r = np.exp(ln) * _cf(aa, bb, xx) / aa
        out[inner] = np.where(swap, 1.0 - r, r)
    return np.clip(out, 0.0, 1.0).reshape(shape)


def _cf(a, b, x):
    tiny = 1e-300
    c = np.ones_like(x)
    d = 1.0 - (a + b) * x / (a + 1.0)
    d = 1.0 / np.where(np.abs(d) > tiny, d, tiny)
    h = d.copy()
    for m in range(1, 400):
        m2 = 2 * m
        for num in (m * (b - m) * x / ((a + m2 - 1) * (a + m2)),
                    -(a + m) * (a + b + m) * x / ((a + m2) * (a + m2 + 1))):
            d = 1.0 + num * d
            d = 1.0 / np.where(np.abs(d) > tiny, d, tiny)
            c = 1.0 + num / c
            c = np.where(np.abs(c) > tiny, c, tiny)
            h *= d * c
        if np.all(np.abs(d * c - 1.0) < 1e-13):
            break
    return h


def holm(ps):
    """Holm's step-down adjusted p values (same order as ps)."""
    ps = np.asarray(ps, dtype=np.float64)
    m = len(ps)
    order = np.argsort(ps)
    adj = np.empty(m)
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * ps[i]))
        adj[i] = running
    return adj


def welch(a, b):
    """Welch's t of mean(b) - mean(a), its Welch-Satterthwaite degrees of freedom and p."""
    ka, kb = len(a), len(b)
    va, vb = a.var(ddof=1) / ka, b.var(ddof=1) / kb
    d = b.mean() - a.mean()
    se = math.sqrt(va + vb)
    if se == 0:
        return d, se, (math.copysign(math.inf, d) if d else 0.0), math.inf, (0.0 if d else 1.0)
    nu = (va + vb) ** 2 / (va * va / (ka - 1) + vb * vb / (kb - 1))
    t = d / se
    return d, se, t, nu, float(t_tail(t, nu))


def grids(h, w):
    for s in SCALES:
        if 2 * s > min(h, w):
            continue
        for oy, ox in ((0, 0), (0, s // 2), (s // 2, 0), (s // 2, s // 2)):
            yield s, oy, ox, (h - oy) // s, (w - ox) // s


def blocks(img, g, f=np.sum):
    """Sums (or f) of img (..., h, w, 3) over the blocks of grid g: (..., ny, nx, 3)."""
    s, oy, ox, ny, nx = g
    c = img[..., oy:oy + ny * s, ox:ox + nx * s, :]
    c = c.reshape(c.shape[:-3] + (ny, s, nx, s, 3))
    return f(c, axis=(-4, -2))


def block_variance(X, g, correlated):
    """Variance of one side's mean block (times n^2, as a block sum) and its fourth-moment term
    for Welch-Satterthwaite. Independent pixels: the per-pixel variances summed over the block
    (hundreds of degrees of freedom). Correlated pixels (a splatting filter spreads one sample
    over several pixels, so the sum underestimates the block's variance: the design factor):
    the variance of the runs' block sums, with K - 1 degrees of freedom."""
    k = len(X)
    if correlated:
        v = blocks(X, g).var(axis=0, ddof=1) / k
        return v, v * v / (k - 1)
    vp = X.var(axis=0, ddof=1) / k
    return blocks(vp, g), blocks(vp * vp, g) / (k - 1)


def block_tests(A, B, sims=0, seed=1, correlated=(False, False)):
    """Per block and channel: t, degrees of freedom, p, and where (scale, offset, index); design
    factors; with sims > 0, the number of independent tests the blocks are worth (simulated).
    correlated[i]: side i's pixels are correlated within a run (see block_variance)."""
    ka, kb = len(A), len(B)
    h, w = A.shape[1:3]
    va = A.var(axis=0, ddof=1) / ka  # per-pixel variance of side A's mean image
    vb = B.var(axis=0, ddof=1) / kb
    ma, mb = A.mean(axis=0), B.mean(axis=0)
    # A floor for pixels without noise (an emitter seen directly): two renderers' float
    # arithmetic differs there by ~1e-7 relative, which is no difference for this check.
    floor = (FLOOR * np.maximum(np.abs(ma), np.abs(mb))) ** 2
    rows = []  # (scale, oy, ox, by, bx, channel, d_rel, t, nu, p)
    design = {}
    ses = []
    for g in grids(h, w):
        s, oy, ox, ny, nx = g
        n = s * s
        d = (blocks(mb, g) - blocks(ma, g)) / n
        ref = blocks(ma, g) / n
        (wa, qa), (wb, qb) = block_variance(A, g, correlated[0]), block_variance(B, g, correlated[1])
        s2a, s2b = wa / n**2, wb / n**2
        q = (qa + qb) / n**4
        s2 = s2a + s2b + blocks(floor, g) / n**2
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(s2 > 0, d / np.sqrt(s2), np.where(d != 0, np.inf * np.sign(d), 0.0))
            nu = np.where(q > 0, s2 * s2 / q, np.inf)
            drel = np.where(ref != 0, d / ref, 0.0)
        nu = np.where(np.isfinite(nu), nu, 1e9)
        live = (s2 > 0) | (d != 0)
        p = np.ones_like(t)
        p[live] = t_tail(np.where(np.isfinite(t[live]), t[live], 1e150), nu[live])
        for by, bx, c in zip(*np.nonzero(live)):
            rows.append((s, oy, ox, by, bx, c, drel[by, bx, c], t[by, bx, c], nu[by, bx, c], p[by, bx, c]))
        with np.errstate(divide="ignore"):
            ses.append(np.where(s2 > 0, 1.0 / np.sqrt(s2), 0.0))  # 1 / standard error of the block mean
        if oy == 0 and ox == 0:
            # design factor: variance of the runs' block means over the summed pixel variances
            fa, fb = blocks(A, g, np.mean), blocks(B, g, np.mean)
            pa, pb = blocks(va, g) / n**2, blocks(vb, g) / n**2
            ok = (pa > 0) & (pb > 0)
            design[s] = (float(np.mean(fa.var(axis=0, ddof=1)[ok] / ka / pa[ok])),
                         float(np.mean(fb.var(axis=0, ddof=1)[ok] / kb / pb[ok])))
    # Optionally (--sims), the number of independent tests the m block tests are worth: null
    # simulations with the data's own covariance. Each pixel's difference is redrawn as a
    # Gaussian mix of its runs' residuals (independent weights per pixel and run: each pixel
    # keeps its 3 x 3 channel covariance, pixels are independent, every block's z is exactly
    # standard normal), and the smallest normal p over the same blocks recorded. Those minima
    # are Beta(1, m_eff) for m_eff independent tests; m_eff is its maximum likelihood estimate.
    m_eff = None
    if sims:
        rng = np.random.default_rng(seed)
        ra = (A - ma) / math.sqrt(ka * (ka - 1))
        rb = (B - mb) / math.sqrt(kb * (kb - 1))
        mins = []
        for _ in range(sims):
            noise = (np.einsum("khw,khwc->hwc", rng.standard_normal(B.shape[:3]), rb)
                     - np.einsum("khw,khwc->hwc", rng.standard_normal(A.shape[:3]), ra))
            zmax = 0.0
            for g, inv in zip(grids(h, w), ses):
                zmax = max(zmax, float(np.max(np.abs(blocks(noise, g) / (g[0] * g[0]) * inv))))
            mins.append(math.erfc(zmax / math.sqrt(2.0)))
        mins = np.clip(np.array(mins), 1e-300, 1 - 1e-16)
        m_eff = -len(mins) / float(np.sum(np.log1p(-mins)))
    return rows, design, m_eff


def scene_key(path: Path) -> str:
    h = hashlib.sha1(path.read_bytes())
    for f in sorted(path.parent.iterdir()):
        if f.suffix in (".ply", ".obj", ".serialized") and not f.name.startswith("."):
            h.update(f.name.encode())
            h.update(f.read_bytes())
    return h.hexdigest()[:16]


def file_key(path: Path) -> str:
    return hashlib.sha1(Path(path).read_bytes()).hexdigest()[:16]


class Renderers:
    def __init__(self, a):
        self.a = a
        self.mi = None
        self.scene = None
        self.rendered = {"mitsuba": 0, "wisp": 0}
        self.cache = Path(a.cache) if a.cache else None
        if self.cache:
            self.cache.mkdir(parents=True, exist_ok=True)
        self._mkey = None
        self._wkey = None

    def load_mitsuba(self):
        if self.mi is None:
            import mitsuba as mi
            try:
                mi.set_variant(self.a.variant)
            except Exception as e:  # no LLVM: the scalar variant renders the same, slower
                print(f"variant {self.a.variant} unavailable ({e}); using scalar_rgb", file=sys.stderr)
                self.a.variant = "scalar_rgb"
                mi.set_variant(self.a.variant)
            self.mi = mi
        return self.mi

    def mitsuba_splats(self):
        """Whether the scene's Mitsuba film splats samples over several pixels."""
        mi = self.load_mitsuba()
        if self.scene is None:
            self.scene = mi.load_file(self.a.scene)
        return splats(repr(self.scene.sensors()[0].film()))

    def key(self, which, seed):
        a = self.a
        if which == "mitsuba":
            if self._mkey is None:
                self._mkey = f"mitsuba-{self.load_mitsuba().__version__}-{a.variant}-{scene_key(Path(a.scene))}"
            base = self._mkey
        else:
            if self._wkey is None:
                self._wkey = f"wisp-{file_key(a.wisp)}-{scene_key(Path(a.wisp_scene or a.scene))}"
            base = self._wkey
        spp = (a.wisp_spp or a.spp) if which == "wisp" else a.spp
        return f"{base}-{spp}spp-seed{seed}.npy"

    def runs(self, which, seeds):
        """The runs' images (K, h, w, 3) and their render time in seconds (cached or now)."""
        out = []
        seconds = 0.0
        for seed in seeds:
            f = self.cache / self.key(which, seed) if self.cache else None
            if f is not None:
                self.claim(f)
            if f is not None and f.exists():
                out.append(np.load(f).astype(np.float64))
                tf = f.with_suffix(".seconds")
                seconds += float(tf.read_text()) if tf.exists() else 0.0
                continue
            t0 = time.time()
            img = self.render(which, seed)
            dt = time.time() - t0
            seconds += dt
            self.rendered[which] += 1
            if f is not None:
                tmp = f.with_suffix(f".{os.getpid()}.npy")
                np.save(tmp, img.astype(np.float32))
                f.with_suffix(".seconds").write_text(f"{dt:.3f}\n")
                os.replace(tmp, f)
                f.with_suffix(".lock").unlink(missing_ok=True)
            out.append(img.astype(np.float32).astype(np.float64))
        return np.stack(out), seconds

    @staticmethod
    def claim(f):
        """Wait while another check renders run f (its lock file), then lock it if still missing."""
        lock = f.with_suffix(".lock")
        while not f.exists():
            try:
                os.close(os.open(lock, os.O_CREAT | os.O_EXCL))
                return
            except FileExistsError:
                try:
                    if time.time() - lock.stat().st_mtime > 1800:  # left by a killed check
                        lock.unlink()
                except FileNotFoundError:
                    pass
                time.sleep(2)

    def render(self, which, seed):
        a = self.a
        mi = self.load_mitsuba()
        if which == "mitsuba":
            if self.scene is None:
                self.scene = mi.load_file(a.scene)
            return np.array(mi.render(self.scene, seed=seed, spp=a.spp), dtype=np.float64)[..., :3]
        with tempfile.TemporaryDirectory(prefix="wisp-mitsuba-check-") as tmp:
            out = Path(tmp) / "w.exr"
            subprocess.run([a.wisp, "render", a.wisp_scene or a.scene, "--method", "pt", "--passes",
                            str(a.wisp_spp or a.spp), "--samples-per-pass", "1", "--seed", str(seed), "--quiet",
                            "-o", str(out)], check=True, stdout=subprocess.DEVNULL)
            return np.array(mi.Bitmap(str(out)).convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.Float32,
                                                       False))[..., :3].astype(np.float64)


def read_runs(d, mi):
    """Mitsuba runs rendered beforehand: DIR/run*.exr with run*.json (spp, render_seconds)."""
    files = sorted(d.glob("run*.exr"))
    if len(files) < 2:
        sys.exit(f"{d}: fewer than two run*.exr")
    imgs, seconds, spps, films = [], 0.0, set(), set()
    for f in files:
        meta = json.loads(f.with_suffix(".json").read_text())
        seconds += meta["render_seconds"]
        spps.add(meta["spp"])
        films.add(meta.get("film_repr", ""))
        bmp = mi.Bitmap(str(f)).convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.Float32, False)
        imgs.append(np.array(bmp)[..., :3].astype(np.float64))
    if len(spps) != 1:
        sys.exit(f"{d}: runs of different samples per pixel {sorted(spps)}")
    return np.stack(imgs), seconds, range(0, len(files)), spps.pop(), splats(films.pop())


def splats(film_repr):
    """Whether a Mitsuba film's filter spreads a sample over several pixels (all but the box)."""
    return "BoxFilter" not in film_repr


def fmt_p(p):
    return f"{p:.2g}" if p < 0.001 else f"{p:.3f}"


def family(argv):
    """`mitsuba-check.py family OUT.md JSON...`: Holm over every test of the report."""
    out, files = argv[0], argv[1:]
    parts = [json.loads(Path(f).read_text()) for f in files]
    names, ps, owner = [], [], []
    for i, part in enumerate(parts):
        for test in part["tests"]:
            names.append(test["name"])
            ps.append(test["p"])
            owner.append(i)
    adj = holm(ps)
    lines = ["### Verdicts (Holm over the whole report)", "",
             f"All {len(ps)} tests of this report ({len(parts)} scenes, four tests each: the means of R, G "
             f"and B, and the blocks) are one family: Holm's step-down procedure at family-wise level {ALPHA} (if every "
             f"scene agrees, some scene is called DIFFER with probability at most {ALPHA:.0%}). A scene "
             f"differs if any of its tests is rejected.", "",
             "| scene | smallest p (test) | Holm-adjusted | verdict |", "| --- | --- | --- | --- |"]
    bad = 0
    for i, part in enumerate(parts):
        idx = [j for j in range(len(ps)) if owner[j] == i]
        j = min(idx, key=lambda j: ps[j])
        rejected = [names[k] for k in idx if adj[k] < ALPHA]
        bad += bool(rejected)
        verdict = "DIFFER (" + ", ".join(rejected) + ")" if rejected else "agree"
        lines.append(f"| {part['title']} | {fmt_p(ps[j])} ({names[j]}) | {fmt_p(adj[j])} | {verdict} |")
    lines.append("")
    text = "\n".join(lines) + "\n"
    Path(out).write_text(text)
    print(text)
    return 1 if bad else 0


def main(argv):
    if argv and argv[0] == "family":
        return family(argv[1:])
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("scene", help="a Mitsuba 3 XML file")
    p.add_argument("--wisp", default="target/release/wisp")
    p.add_argument("--runs", type=int, default=8, help="runs per side")
    p.add_argument("--spp", type=int, default=64, help="samples per pixel of each run")
    p.add_argument("--variant", default=os.environ.get("WISP_PEER_VARIANT", "llvm_ad_rgb"))
    p.add_argument("--title", default=None)
    p.add_argument("--seed-offset", type=int, default=0, help="first run's seed (for a repeat)")
    p.add_argument("--wisp-scene", help="render this file with wisp instead (a negative control)")
    p.add_argument("--self", choices=("mitsuba", "wisp"), dest="self_",
                   help="compare this renderer with itself (disjoint seeds): a calibration check")
    p.add_argument("--plant", help="X,Y,SIZE,FACTOR: scale a SIZE x SIZE patch of side B's runs (a planted bias)")
    p.add_argument("--cache", help="directory of cached runs")
    p.add_argument("--mitsuba-runs", help="read Mitsuba's runs from DIR/run*.exr (rendered by scripts/peer-render.py) instead of rendering them")
    p.add_argument("--wisp-spp", type=int, help="samples per pixel of each wisp run (default: --spp)")
    p.add_argument("--block-variance", choices=("auto", "runs"), default="auto",
                   help="block variances from the summed per-pixel variances where pixels are independent "
                        "(auto), or from the runs' block means on both sides (runs: for heavy-tailed scenes)")
    p.add_argument("--json", help="write the p values here (for `mitsuba-check.py family`)")
    p.add_argument("--sims", type=int, default=0,
                   help="simulate the null this many times to estimate how many independent tests the blocks are")
    p.add_argument("--tmap", type=int, default=0, help="print the t of the aligned blocks of this size")
    p.add_argument("-o", "--output")
    a = p.parse_args(argv)

    r = Renderers(a)
    k, off = a.runs, a.seed_offset
    if a.self_ == "mitsuba":
        sides = (("Mitsuba A", "mitsuba", range(off, off + k)), ("Mitsuba B", "mitsuba", range(off + k, off + 2 * k)))
    elif a.self_ == "wisp":
        sides = (("wisp A", "wisp", range(1000 + off, 1000 + off + k)),
                 ("wisp B", "wisp", range(1000 + off + k, 1000 + off + 2 * k)))
    else:
        sides = (("Mitsuba", "mitsuba", range(off, off + k)), ("wisp", "wisp", range(1000 + off, 1000 + off + k)))
    (na, ra, sa), (nb, rb, sb) = sides
    if a.mitsuba_runs and ra == "mitsuba":
        A, ta, sa, a.spp, splat_a = read_runs(Path(a.mitsuba_runs), r.load_mitsuba())
    else:
        A, ta = r.runs(ra, sa)
        splat_a = ra == "mitsuba" and r.mitsuba_splats()
    B, tb = r.runs(rb, sb)
    # wisp samples its filter (importance sampling): its pixels are independent.
    splat_b = rb == "mitsuba" and r.mitsuba_splats()
    if a.block_variance == "runs":
        # Heavy tails (rare bright paths, such as caustics from hidden emitters): a run's
        # pixels miss them together often enough that a block's summed per-pixel variance
        # is far too certain; the runs' spread is not fooled by that.
        splat_a = splat_b = True
    if A.shape != B.shape:
        sys.exit(f"image sizes differ: {na} {A.shape[1:]}, {nb} {B.shape[1:]}")
    planted = None
    if a.plant:
        x, y, size, factor = a.plant.split(",")
        x, y, size, factor = int(x), int(y), int(size), float(factor)
        B[:, y:y + size, x:x + size, :] *= factor
        planted = (x, y, size, factor)

    lines = []
    say = lines.append
    title = a.title or Path(a.scene).parent.name
    h, w = A.shape[1:3]
    mi = r.load_mitsuba()
    say(f"### {title}: {a.scene}" + (f" (wisp: {a.wisp_scene})" if a.wisp_scene else ""))
    say("")
    spp_b = (a.wisp_spp or a.spp) if rb == "wisp" else a.spp
    runs_of = (f"{A.shape[0]} and {B.shape[0]} independent runs of {a.spp} and {spp_b} samples per pixel"
               if (A.shape[0], a.spp) != (B.shape[0], spp_b) else f"{k} independent runs of {a.spp} samples per pixel per side")
    src = f" (read from {a.mitsuba_runs})" if a.mitsuba_runs else ""
    say(f"{w} x {h} pixels; {runs_of}; {na} seeds "
        f"{sa.start}-{sa.stop - 1}{src}, {nb} seeds {sb.start}-{sb.stop - 1}; Mitsuba {mi.__version__} "
        f"`{a.variant}` `path`, wisp `pt`; render time {na} {ta:.0f} s, {nb} {tb:.0f} s "
        f"({r.rendered['mitsuba'] + r.rendered['wisp']} runs rendered now, the rest from the cache)."
        + (f" Planted bias: side B's runs x {planted[3]} in the {planted[2]} x {planted[2]} patch at "
           f"x {planted[0]}, y {planted[1]}." if planted else ""))
    say("")
    tests = []
    say(f"| channel | {na} mean | {nb} mean | {nb} / {na} - 1 | combined s.e. (relative) | t | d.o.f. | p |")
    say("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for c, name in enumerate("RGB"):
        ma, mb = A[..., c].mean(axis=(1, 2)), B[..., c].mean(axis=(1, 2))
        d, se, t, nu, pv = welch(ma, mb)
        ref = ma.mean()
        rel = d / ref if ref else 0.0
        ser = se / ref if ref else 0.0
        say(f"| {name} | {ma.mean():.6f} | {mb.mean():.6f} | {rel:+.4%} | {ser:.4%} | {t:+.2f} | {nu:.1f} | {fmt_p(pv)} |")
        tests.append({"name": f"{name} mean", "p": pv, "t": t, "nu": nu, "rel": rel})
    say("")

    rows, design, m_eff = block_tests(A, B, a.sims, correlated=(splat_a, splat_b))
    ps = np.array([q[9] for q in rows])
    m = len(rows)
    p_blocks = float(-np.expm1(m * np.log1p(-ps.min()))) if m else 1.0
    worst = sorted(rows, key=lambda q: q[9])[:5]
    fine = [q for q in rows if q[0] == SCALES[0] and q[1] == 0 and q[2] == 0]
    pf = np.array([q[9] for q in fine])
    tf = np.array([q[7] for q in fine])
    say(f"Blocks: {m} tests (blocks of {', '.join(str(s) for s in SCALES if 2 * s <= min(h, w))} pixels, "
        f"four offsets each, 3 channels)"
        + (f", worth {m_eff:.0f} independent ones by {a.sims} simulations of the null" if m_eff else "")
        + f"; smallest p {fmt_p(float(ps.min()))}, corrected (Sidak) {fmt_p(p_blocks)}. The five smallest:")
    say("")
    say(f"| block (x, y, size) | channel | {nb} / {na} - 1 | t | d.o.f. | p |")
    say("| --- | --- | --- | --- | --- | --- |")
    for s, oy, ox, by, bx, c, drel, t, nu, pv in worst:
        say(f"| {ox + bx * s}, {oy + by * s}, {s} | {'RGB'[c]} | {drel:+.3%} | {t:+.2f} | {nu:.0f} | {fmt_p(pv)} |")
    say("")
    tf2 = tf[np.isfinite(tf)]
    say(f"Calibration, for scale (the {len(fine)} aligned {SCALES[0]} x {SCALES[0]} blocks and channels): "
        f"share of p below 0.1, 0.01, 0.001: {np.mean(pf < 0.1):.3f}, {np.mean(pf < 0.01):.4f}, "
        f"{np.mean(pf < 0.001):.4f}; mean t^2 {np.mean(tf2 * tf2):.3f}. Design factor (variance of the "
        f"runs' block means / summed pixel variances; 1 if pixels are independent), {na} and {nb}: "
        + "; ".join(f"{s} px {fa:.3f}, {fb:.3f}" for s, (fa, fb) in design.items()) + ". Block variances: "
        + (f"both from the runs (--block-variance runs)." if a.block_variance == "runs" else
           ", ".join(f"{n} {'from the runs (its filter splats)' if c else 'summed over pixels'}"
                     for n, c in ((na, splat_a), (nb, splat_b))) + "."))
    say("")
    tests.append({"name": "blocks", "p": p_blocks, "p_min": float(ps.min()), "m": m, "m_eff": m_eff})
    if planted:
        x, y, size, factor = planted
        sl = (slice(None), slice(y, y + size), slice(x, x + size))
        pa, pb = A[sl].mean(axis=(1, 2)), B[sl].mean(axis=(1, 2))
        vpa = (A[sl].var(axis=0, ddof=1) / k).sum(axis=(0, 1)) / size**4
        vpb = (B[sl].var(axis=0, ddof=1) / k).sum(axis=(0, 1)) / size**4
        ref = pa.mean(axis=0)
        d = pb.mean(axis=0) - ref
        se = np.sqrt(vpa + vpb)
        say("The planted patch itself, as one block (R, G, B): " + "; ".join(
            f"{d[c] / ref[c]:+.2%} +- {se[c] / ref[c]:.2%} (t {d[c] / se[c]:+.1f})" for c in range(3))
            + ": the standard error says what size of bias a patch this big can show.")
        say("")
    if a.tmap:
        s = a.tmap
        for c, name in enumerate("RGB"):
            grid = {(by, bx): t for (sc, oy, ox, by, bx, ch, _, t, _, _) in rows if sc == s and oy == 0 and ox == 0 and ch == c}
            ny, nx = h // s, w // s
            say(f"t of the aligned {s} x {s} blocks, {name} (row 0 at the top):")
            say("")
            say("```")
            for by in range(ny):
                say(" ".join(f"{grid.get((by, bx), 0.0):+5.1f}" for bx in range(nx)))
            say("```")
            say("")
    adj = holm([q["p"] for q in tests])
    rejected = [q["name"] for q, pa in zip(tests, adj) if pa < ALPHA]
    say(f"Holm-adjusted p (R, G, B means; blocks): {', '.join(fmt_p(x) for x in adj)}. Verdict on its own "
        f"(Holm over these four tests at family-wise level {ALPHA}): "
        + ("DIFFER (" + ", ".join(rejected) + ")" if rejected else "agree") + ".")
    report = "\n".join(lines) + "\n"
    print(report)
    if a.output:
        Path(a.output).write_text(report)
    if a.json:
        Path(a.json).write_text(json.dumps({"title": title, "tests": tests}, indent=1))
    return 1 if rejected else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
