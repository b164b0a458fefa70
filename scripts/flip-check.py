"""wisp's HDR-FLIP against NVIDIA's reference implementation (flip-evaluator on PyPI).

  flip-check.py synthetic REF.exr TEST.exr FINE.exr   writes a synthetic HDR pair, and a
                                                test with 1% noise alone (a converged render)
  flip-check.py compare WISP LABEL REF TEST ... prints one Markdown row per pair

For each pair it runs `wisp flip REF TEST -o MAP.exr` and flip_evaluator.evaluate(ref, test,
"HDR") on the same EXRs (read by flip-evaluator's own loader), and prints both means, their
relative difference, both exposure ranges, the largest per-pixel difference of the maps, and
what HDR-FLIP would be if every tone-mapped exposure were quantised to 8-bit sRGB first (the
only input the nv-flip crate takes), computed with flip-evaluator's LDR-FLIP.
"""
import struct
import subprocess
import sys

import numpy as np
import flip_evaluator as fe


def write_exr(path, rgb):
    """A minimal scanline OpenEXR writer: 32-bit float B, G, R channels, no compression."""
    h, w, _ = rgb.shape

    def attr(name, kind, data):
        return name.encode() + b"\0" + kind.encode() + b"\0" + struct.pack("<i", len(data)) + data

    chlist = b"".join(c.encode() + b"\0" + struct.pack("<iB3xii", 2, 0, 1, 1) for c in "BGR") + b"\0"
    box = struct.pack("<iiii", 0, 0, w - 1, h - 1)
    header = (
        struct.pack("<ii", 20000630, 2)
        + attr("channels", "chlist", chlist)
        + attr("compression", "compression", b"\0")
        + attr("dataWindow", "box2i", box)
        + attr("displayWindow", "box2i", box)
        + attr("lineOrder", "lineOrder", b"\0")
        + attr("pixelAspectRatio", "float", struct.pack("<f", 1.0))
        + attr("screenWindowCenter", "v2f", struct.pack("<ff", 0.0, 0.0))
        + attr("screenWindowWidth", "float", struct.pack("<f", 1.0))
        + b"\0"
    )
    line_bytes = 3 * 4 * w
    start = len(header) + 8 * h
    offsets = b"".join(struct.pack("<Q", start + y * (8 + line_bytes)) for y in range(h))
    lines = []
    for y in range(h):
        row = rgb[y].astype("<f4")
        data = row[:, 2].tobytes() + row[:, 1].tobytes() + row[:, 0].tobytes()
        lines.append(struct.pack("<ii", y, len(data)) + data)
    with open(path, "wb") as f:
        f.write(header + offsets + b"".join(lines))


def synthetic(ref_path, test_path, fine_path):
    """A 160 x 120 HDR scene: a bright emitter (luminance about 50), smooth gradients, a sharp
    edge and fine texture; the test has multiplicative noise, a shifted edge and a dimmer
    emitter, the fine test 1% noise alone. Deterministic (seeded)."""
    h, w = 120, 160
    y, x = np.mgrid[0:h, 0:w].astype(np.float64)
    u, v = x / w, y / h
    emitter = 50.0 * np.exp(-((u - 0.75) ** 2 + (v - 0.25) ** 2) * 400.0)
    base = np.stack([0.05 + 0.6 * u, 0.1 + 0.3 * v, 0.2 + 0.1 * np.sin(x / 5.0)], -1)
    base[:, : w // 3] *= 0.2
    texture = 1.0 + 0.2 * np.sin(x * 1.3) * np.cos(y * 0.9)
    ref = base * texture[..., None] + emitter[..., None] * np.array([1.0, 0.9, 0.7])
    rng = np.random.default_rng(14)
    test = ref * np.exp(rng.normal(0.0, 0.25, ref.shape))
    test[:, w // 3 : w // 3 + 3] = ref[:, w // 3 - 3 : w // 3]
    test += (0.7 - 1.0) * emitter[..., None] * np.array([1.0, 0.9, 0.7])
    fine = ref * np.exp(rng.normal(0.0, 0.01, ref.shape))
    write_exr(ref_path, np.maximum(ref, 0.0).astype(np.float32))
    write_exr(test_path, np.maximum(test, 0.0).astype(np.float32))
    write_exr(fine_path, np.maximum(fine, 0.0).astype(np.float32))


def aces(x):
    k = [0.6 * 0.6 * 2.51, 0.6 * 0.03, 0.0, 0.6 * 0.6 * 2.43, 0.6 * 0.59, 0.14]
    return (x * x * k[0] + x * k[1] + k[2]) / (x * x * k[3] + x * k[4] + k[5])


def srgb(c):
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1 / 2.4) - 0.055)


def eight_bit_hdr_flip(ref, test, params):
    """HDR-FLIP over flip-evaluator's own exposures, each tone-mapped exposure quantised to
    8-bit sRGB before LDR-FLIP, as an 8-bit-input LDR-FLIP (nv-flip) would have to see it."""
    start, stop, n = params["startExposure"], params["stopExposure"], params["numExposures"]
    best = np.zeros(ref.shape[:2], np.float32)
    for i in range(n):
        e = start + i * (stop - start) / (n - 1)
        q = [np.round(srgb(np.clip(aces(im * 2.0 ** e), 0, 1)) * 255) / 255 for im in (ref, test)]
        m, _, _ = fe.evaluate(q[0].astype(np.float32), q[1].astype(np.float32), "LDR",
                              inputsRGB=True, applyMagma=False)
        best = np.maximum(best, m.reshape(best.shape))
    return float(best.mean())


def compare(wisp, pairs):
    print("| pair | wisp | flip-evaluator | relative difference | exposures (wisp; flip-evaluator) "
          "| largest per-pixel difference | 8-bit sRGB exposures |")
    print("| --- | ---: | ---: | ---: | --- | ---: | ---: |")
    worst = 0.0
    for label, ref_path, test_path in pairs:
        map_path = test_path + ".flipmap.exr"
        out = subprocess.run([wisp, "flip", ref_path, test_path, "-o", map_path],
                             check=True, capture_output=True, text=True).stdout
        kv = dict(line.split("=", 1) for line in out.splitlines())
        ref, test = fe.load(ref_path), fe.load(test_path)
        fmap, fmean, params = fe.evaluate(ref, test, "HDR", applyMagma=False)
        fmap = fmap.reshape(ref.shape[:2])
        wmap = fe.load(map_path)[..., 0]
        rel = (float(kv["mean_flip"]) - fmean) / fmean
        worst = max(worst, abs(rel))
        eight = eight_bit_hdr_flip(ref, test, params)
        print(f"| {label} | {float(kv['mean_flip']):.6f} | {fmean:.6f} | {rel:+.2e} "
              f"| {float(kv['start_exposure']):.3f} to {float(kv['stop_exposure']):.3f}, {kv['exposures']}; "
              f"{params['startExposure']:.3f} to {params['stopExposure']:.3f}, {params['numExposures']} "
              f"| {np.abs(wmap - fmap).max():.1e} | {eight:.6f} ({(eight - fmean) / fmean:+.1%}) |")
    print()
    print(f"largest relative difference of the means: {worst:.2e}")


if __name__ == "__main__":
    if sys.argv[1] == "synthetic":
        synthetic(sys.argv[2], sys.argv[3], sys.argv[4])
    elif sys.argv[1] == "compare":
        args = sys.argv[3:]
        compare(sys.argv[2], [tuple(args[i : i + 3]) for i in range(0, len(args), 3)])
    else:
        sys.exit(__doc__)
