#!/usr/bin/env python3
"""Writes tests/data/two-shapes.serialized, a Mitsuba .serialized file of two shapes, with
struct and zlib (independently of wisp's reader), then checks that Mitsuba 3 reads back what
was written. Run with a Python that has `mitsuba` (3.x) installed:

    python scripts/serialized-test-data.py

Shape 0 (single precision, version 4 layout): a unit quad in the z = 0.5 plane with normals
and texture coordinates. Shape 1 (double precision): a triangle with vertex colours and no
normals, which Mitsuba skips over.
"""

import struct
import zlib
from pathlib import Path

import numpy as np

OUT = Path(__file__).resolve().parent.parent / "tests" / "data" / "two-shapes.serialized"

QUAD = dict(
    name="quad",
    flags=0x0001 | 0x0002 | 0x1000,
    positions=[(-1, -1, 0.5), (1, -1, 0.5), (1, 1, 0.5), (-1, 1, 0.5)],
    normals=[(0, 0, 1), (0, 0.6, 0.8), (0, 0, 1), (0.6, 0, 0.8)],
    uvs=[(0, 0), (1, 0), (1, 1), (0.25, 0.75)],
    colors=None,
    faces=[(0, 1, 2), (0, 2, 3)],
)
TRIANGLE = dict(
    name="triangle",
    flags=0x0008 | 0x2000,
    positions=[(0.1, 0.2, 0.3), (2.5, 0.125, -1.0), (0.0, 3.0, 1.0 / 3.0)],
    normals=None,
    uvs=None,
    colors=[(1, 0, 0), (0, 1, 0), (0, 0, 1)],
    faces=[(0, 1, 2)],
)


def shape_bytes(s):
    fmt = "<d" if s["flags"] & 0x2000 else "<f"
    raw = struct.pack("<I", s["flags"]) + s["name"].encode() + b"\0"
    raw += struct.pack("<QQ", len(s["positions"]), len(s["faces"]))
    for key in ("positions", "normals", "uvs", "colors"):
        for v in s[key] or []:
            raw += b"".join(struct.pack(fmt, x) for x in v)
    for f in s["faces"]:
        raw += struct.pack("<III", *f)
    return struct.pack("<HH", 0x041C, 4) + zlib.compress(raw)


def main():
    data = b""
    offsets = []
    for s in (QUAD, TRIANGLE):
        offsets.append(len(data))
        data += shape_bytes(s)
    data += b"".join(struct.pack("<Q", o) for o in offsets) + struct.pack("<I", len(offsets))
    OUT.write_bytes(data)

    import mitsuba as mi

    mi.set_variant("scalar_rgb")
    for index, s in enumerate((QUAD, TRIANGLE)):
        mesh = mi.load_dict(
            {"type": "serialized", "filename": str(OUT), "shape_index": index}
        )
        params = mi.traverse(mesh)
        p = np.array(params["vertex_positions"]).reshape(-1, 3)
        assert np.allclose(p, s["positions"], atol=1e-6), p
        f = np.array(params["faces"]).reshape(-1, 3)
        assert (f == np.array(s["faces"])).all(), f
        if s["normals"]:
            n = np.array(params["vertex_normals"]).reshape(-1, 3)
            assert np.allclose(n, s["normals"], atol=1e-6), n
        if s["uvs"]:
            t = np.array(params["vertex_texcoords"]).reshape(-1, 2)
            assert np.allclose(t, s["uvs"], atol=1e-6), t
        print(f"shape {index}: Mitsuba {mi.__version__} reads {len(p)} vertices, {len(f)} faces")
    print(f"wrote {OUT} ({len(data)} bytes)")


if __name__ == "__main__":
    main()
