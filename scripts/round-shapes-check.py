#!/usr/bin/env python3
"""Checks the conventions wisp's tessellated `disk` and `cylinder` copy from Mitsuba 3 against
Mitsuba itself (run with a Python that has `mitsuba` 3.x):

    python scripts/round-shapes-check.py

- Mitsuba's `coordinate_system` (the frame about a cylinder's axis) equals the formula in
  `src/scene/mitsuba/mesh.rs` (`frame_about`), printed for the axis tests/mitsuba.rs uses;
- a cylinder's hit uv is (phi / 2 pi, z / length), phi from that frame's first tangent, and its
  normal the outward radial direction;
- a disk's hit uv is (r, phi / 2 pi), its normal +z.
"""

import math

import mitsuba as mi


def frame_about(n):
    sign = math.copysign(1.0, n[2])
    a = -1.0 / (sign + n[2])
    b = n[0] * n[1] * a
    return (
        (1.0 + sign * n[0] * n[0] * a, sign * b, -sign * n[0]),
        (b, sign + n[1] * n[1] * a, -n[1]),
    )


def close(x, y, tol=1e-5):
    return all(abs(a - b) < tol for a, b in zip(x, y))


def main():
    mi.set_variant("scalar_rgb")
    for n in [(0, 0, 1), (0.36, 0.48, 0.8), (0.6, 0, -0.8), (0, -1, 0)]:
        s, t = mi.coordinate_system(mi.Vector3f(n))
        fs, ft = frame_about(n)
        assert close(s, fs) and close(t, ft), (n, s, t, fs, ft)
        print(f"frame about {n}: s = {list(s)}, t = {list(t)}")

    axis = (0.36, 0.48, 0.8)
    p0 = (1.0, 2.0, 3.0)
    length = 2.0
    p1 = tuple(p0[i] + length * axis[i] for i in range(3))
    cyl = mi.load_dict({"type": "cylinder", "p0": p0, "p1": p1, "radius": 0.5})
    s, t = frame_about(axis)
    for phi, z in [(0.3, 0.25), (2.0, 0.7), (4.5, 0.1)]:
        n = [math.cos(phi) * s[i] + math.sin(phi) * t[i] for i in range(3)]
        hit = [p0[i] + z * length * axis[i] + 0.5 * n[i] for i in range(3)]
        o = [hit[i] + 2 * n[i] for i in range(3)]
        si = cyl.ray_intersect(mi.Ray3f(mi.Point3f(o), mi.Vector3f([-x for x in n])))
        assert close(si.uv, (phi / (2 * math.pi), z)), (phi, z, si.uv)
        assert close(si.n, n), (si.n, n)
    print("cylinder: uv (phi / 2 pi, z / length), outward normals")

    disk = mi.load_dict({"type": "disk"})
    for x, y in [(0.3, 0.4), (-0.5, 0.1), (0.2, -0.6)]:
        si = disk.ray_intersect(mi.Ray3f(mi.Point3f(x, y, 1), mi.Vector3f(0, 0, -1)))
        want = (math.hypot(x, y), (math.atan2(y, x) % (2 * math.pi)) / (2 * math.pi))
        assert close(si.uv, want) and close(si.n, (0, 0, 1)), (si.uv, want, si.n)
    print(f"disk: uv (r, phi / 2 pi), normal +z (Mitsuba {mi.__version__})")


if __name__ == "__main__":
    main()
