#!/usr/bin/env python3
"""Mitsuba 3's `bumpmap` and `normalmap` on a rectangle: the values tests/mitsuba.rs checks.

    ~/.cache/wisp-peer/venv/bin/python scripts/mitsuba-perturbation-reference.py

Writes the same two-texel PNGs and XML as the test (a height ramp 0 -> 51/255 along u; a normal
map of one colour) into a temporary directory, loads them with Mitsuba (scalar_rgb), and prints
`eval` (f times the cosine about the perturbed normal, times the shadowing term) and `pdf` at the
point (0.2, -0.2, 0) for each eye and light direction.
"""
import tempfile
from pathlib import Path

import mitsuba as mi
import numpy as np

mi.set_variant("scalar_rgb")

EYES = [(0.0, 0.0, 1.0), (0.95, 0.0, 0.1)]
LIGHTS = [(0.0, 0.0, 1.0), (0.6, 0.0, 0.8), (-0.6, 0.0, 0.8), (0.0, 0.6, 0.8), (0.995, 0.0, 0.0999)]

def main():
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        mi.Bitmap(np.array([[[0, 0, 0], [51, 51, 51]]], dtype=np.uint8)).write(str(d / "h.png"))
        mi.Bitmap(np.array([[[204, 128, 229]]], dtype=np.uint8)).write(str(d / "n.png"))
        for kind, tex in (("bumpmap", '<texture name="height" type="bitmap"><string name="filename" value="h.png"/><boolean name="raw" value="true"/></texture>'),
                          ("normalmap", '<texture name="normalmap" type="bitmap"><string name="filename" value="n.png"/><boolean name="raw" value="true"/></texture>')):
            xml = (f'<scene version="3.0.0"><shape type="rectangle"><bsdf type="{kind}">{tex}'
                   '<bsdf type="diffuse"><rgb name="reflectance" value="0.8"/></bsdf></bsdf></shape></scene>')
            (d / f"{kind}.xml").write_text(xml)
            scene = mi.load_file(str(d / f"{kind}.xml"))
            si = scene.ray_intersect(mi.Ray3f(mi.Point3f(0.2, -0.2, 1.0), mi.Vector3f(0, 0, -1)))
            bsdf = si.bsdf()
            ctx = mi.BSDFContext()
            print(f"{kind}: uv {si.uv}")
            for eye in EYES:
                si.wi = si.to_local(mi.Vector3f(np.array(eye) / np.linalg.norm(eye)))
                for light in LIGHTS:
                    wo = si.to_local(mi.Vector3f(np.array(light) / np.linalg.norm(light)))
                    v = bsdf.eval(ctx, si, wo)
                    p = bsdf.pdf(ctx, si, wo)
                    print(f"  eye {eye} light {light}: eval {v[0]:.6f} pdf {p:.6f}")

if __name__ == "__main__":
    main()
