"""`bitterli-png.py WISP.exr MITSUBA_RUNS_DIR WISP.png MITSUBA.png`: both images as sRGB PNGs by
the same routine (linear values clipped to [0, 1], the sRGB curve, 8 bits), Mitsuba's mean of
DIR/run*.exr box-filtered down to wisp's size. Prints the total samples per pixel of the runs."""
import json
import sys
from pathlib import Path

import mitsuba as mi
import numpy as np

mi.set_variant("scalar_rgb")


def read(path):
    bmp = mi.Bitmap(str(path)).convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.Float32, False)
    return np.array(bmp)[..., :3].astype(np.float64)


def srgb(x):
    x = np.clip(x, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055)


def write(img, path):
    data = np.round(srgb(img) * 255).astype(np.uint8)
    mi.Bitmap(data, mi.Bitmap.PixelFormat.RGB).write(str(path))


wisp_img = read(sys.argv[1])
runs = sorted(Path(sys.argv[2]).glob("run*.exr"))
mean = np.mean([read(f) for f in runs], axis=0)
h, w = wisp_img.shape[:2]
fy, fx = mean.shape[0] // h, mean.shape[1] // w
mean = mean[: h * fy, : w * fx].reshape(h, fy, w, fx, 3).mean(axis=(1, 3))
write(wisp_img, sys.argv[3])
write(mean, sys.argv[4])
print(sum(json.loads(f.with_suffix(".json").read_text())["spp"] for f in runs))
