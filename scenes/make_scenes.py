#!/usr/bin/env python3
"""Generates the test scenes of wisp under scenes/<name>/ (scene.toml, <name>.obj, <name>.mtl)
and scenes/README.md.

Usage:
    python3 scenes/make_scenes.py          # (re)write the scenes; only changed files are touched
    python3 scenes/make_scenes.py --check  # exit 1 if any generated file is missing or differs

Standard library only and deterministic: running it twice gives identical bytes. Every scene is
validated before anything is written: winding of every triangle (walls into the room, blocks and
spheres outward, emitters on the intended side), the OBJ/MTL/TOML subset the loader accepts, and,
for the closed scenes, that random rays from inside all hit a surface from its front side.
Other files in the scene directories (reference renders) are left alone.
"""

import math
import random
import sys
import textwrap
import tomllib
from pathlib import Path

HERE = Path(__file__).resolve().parent

# ---------------------------------------------------------------------------------------------
# Vector helpers and number formatting
# ---------------------------------------------------------------------------------------------


def sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def scale(a, s):
    return (a[0] * s, a[1] * s, a[2] * s)


def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def length(a):
    return math.sqrt(dot(a, a))


def normalize(a):
    n = length(a)
    assert n > 0.0, f"zero-length vector {a}"
    return scale(a, 1.0 / n)


def centroid(points):
    n = len(points)
    return tuple(sum(p[i] for p in points) / n for i in range(3))


def fmt(x):
    """A float as a plain decimal (never exponent notation), shortest round-trip otherwise."""
    x = float(x)
    assert math.isfinite(x), x
    if x == 0.0:
        return "0.0"  # also turns -0.0 into 0.0
    r = repr(x)
    if "e" in r or "E" in r:
        r = f"{x:.20f}".rstrip("0")
        if r.endswith("."):
            r += "0"
        assert float(r) == x, (r, x)
    return r


def fmt_vec(v):
    return " ".join(fmt(c) for c in v)


def toml_vec(v):
    return "[" + ", ".join(fmt(c) for c in v) + "]"


def triangles_of(face):
    """The loader's triangulation: a triangle as is, a quad as (0,1,2), (0,2,3)."""
    if len(face) == 3:
        return [tuple(face)]
    assert len(face) == 4, face
    return [(face[0], face[1], face[2]), (face[0], face[2], face[3])]


def tri_normal(t):
    """n = normalize((v1 - v0) x (v2 - v0)), as the renderer computes it."""
    return normalize(cross(sub(t[1], t[0]), sub(t[2], t[0])))


def reversed_face(face):
    """Same quad, opposite winding; keeps the first vertex, so the diagonal stays 0-2."""
    return [face[0]] + list(reversed(face[1:]))


# ---------------------------------------------------------------------------------------------
# Winding checks
# ---------------------------------------------------------------------------------------------

FINDINGS = []  # human-readable notes on the given data, printed and put into the README
NOTES = []  # notes on this run (e.g. a missing optional source), printed only


def check_facing(label, face, direction, min_cos=0.99):
    """Asserts that both triangles of `face` have normals within acos(min_cos) of `direction`."""
    d = normalize(direction)
    for t in triangles_of(face):
        n = tri_normal(t)
        c = dot(n, d)
        assert c >= min_cos, f"{label}: normal {n} is not along {d} (cos {c})"


def check_exact_normal(label, face, expected):
    for t in triangles_of(face):
        n = tri_normal(t)
        assert all(abs(n[i] - expected[i]) <= 1e-12 for i in range(3)), (
            f"{label}: normal {n} != {expected}"
        )


def planarity(face):
    """Distance of the 4th vertex of a quad from the plane of the first three (mm)."""
    if len(face) == 3:
        return 0.0
    n = tri_normal(face[:3])
    return abs(dot(sub(face[3], face[0]), n))


def orient_outward(label, faces, inside_point):
    """Returns the faces of a closed-ish solid wound outward (as seen from `inside_point`),
    flipping any that are not, and records what it found."""
    out = []
    for i, face in enumerate(faces):
        normals = [tri_normal(t) for t in triangles_of(face)]
        c = centroid(face)
        signs = [dot(n, sub(c, inside_point)) > 0.0 for n in normals]
        assert signs[0] == signs[1], f"{label} face {i}: its two triangles disagree"
        if signs[0]:
            out.append(face)
        else:
            FINDINGS.append(f"{label} face {i} {face} was given inward; flipped to outward")
            out.append(reversed_face(face))
    for i, face in enumerate(out):
        for t in triangles_of(face):
            assert dot(tri_normal(t), sub(centroid(face), inside_point)) > 0.0, (label, i)
    return out


# ---------------------------------------------------------------------------------------------
# Geometry: the Cornell box (Cornell University Program of Computer Graphics data, mm)
# ---------------------------------------------------------------------------------------------

ROOM_CENTRE = (278.0, 274.4, 279.6)

FLOOR = [(552.8, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 559.2), (549.6, 0.0, 559.2)]
CEILING = [(556.0, 548.8, 0.0), (556.0, 548.8, 559.2), (0.0, 548.8, 559.2), (0.0, 548.8, 0.0)]
BACK = [(549.6, 0.0, 559.2), (0.0, 0.0, 559.2), (0.0, 548.8, 559.2), (556.0, 548.8, 559.2)]
RIGHT = [(0.0, 0.0, 559.2), (0.0, 0.0, 0.0), (0.0, 548.8, 0.0), (0.0, 548.8, 559.2)]
LEFT = [(552.8, 0.0, 0.0), (549.6, 0.0, 559.2), (556.0, 548.8, 559.2), (556.0, 548.8, 0.0)]
LIGHT = [(343.0, 548.7, 227.0), (343.0, 548.7, 332.0), (213.0, 548.7, 332.0), (213.0, 548.7, 227.0)]
# cornell-occluded: the light 10 mm below the ceiling, facing up.
LIGHT_UP = [(343.0, 538.8, 227.0), (213.0, 538.8, 227.0), (213.0, 538.8, 332.0), (343.0, 538.8, 332.0)]
# cornell-closed: front wall at z = 0, 1 mm larger than the opening on every side, facing +z.
FRONT = [(-1.0, -1.0, 0.0), (557.0, -1.0, 0.0), (557.0, 549.8, 0.0), (-1.0, 549.8, 0.0)]

SHORT_BLOCK = [
    [(130.0, 165.0, 65.0), (82.0, 165.0, 225.0), (240.0, 165.0, 272.0), (290.0, 165.0, 114.0)],
    [(290.0, 0.0, 114.0), (290.0, 165.0, 114.0), (240.0, 165.0, 272.0), (240.0, 0.0, 272.0)],
    [(130.0, 0.0, 65.0), (130.0, 165.0, 65.0), (290.0, 165.0, 114.0), (290.0, 0.0, 114.0)],
    [(82.0, 0.0, 225.0), (82.0, 165.0, 225.0), (130.0, 165.0, 65.0), (130.0, 0.0, 65.0)],
    [(240.0, 0.0, 272.0), (240.0, 165.0, 272.0), (82.0, 165.0, 225.0), (82.0, 0.0, 225.0)],
]
TALL_BLOCK = [
    [(423.0, 330.0, 247.0), (265.0, 330.0, 296.0), (314.0, 330.0, 456.0), (472.0, 330.0, 406.0)],
    [(423.0, 0.0, 247.0), (423.0, 330.0, 247.0), (472.0, 330.0, 406.0), (472.0, 0.0, 406.0)],
    [(472.0, 0.0, 406.0), (472.0, 330.0, 406.0), (314.0, 330.0, 456.0), (314.0, 0.0, 456.0)],
    [(314.0, 0.0, 456.0), (314.0, 330.0, 456.0), (265.0, 330.0, 296.0), (265.0, 0.0, 296.0)],
    [(265.0, 0.0, 296.0), (265.0, 330.0, 296.0), (423.0, 330.0, 247.0), (423.0, 0.0, 247.0)],
]


def verify_cornell_data():
    """Asserts the winding of the given data; returns the (possibly re-oriented) blocks."""
    # Walls: normals into the room (the left wall leans by 0.33 degrees, hence min_cos 0.99).
    check_facing("floor", FLOOR, (0, 1, 0))
    check_facing("ceiling", CEILING, (0, -1, 0))
    check_facing("back", BACK, (0, 0, -1))
    check_facing("right", RIGHT, (1, 0, 0))
    check_facing("left", LEFT, (-1, 0, 0))
    check_facing("front", FRONT, (0, 0, 1))
    for label, face in [("floor", FLOOR), ("ceiling", CEILING), ("back", BACK), ("right", RIGHT),
                        ("left", LEFT), ("front", FRONT)]:
        for t in triangles_of(face):
            assert dot(tri_normal(t), sub(ROOM_CENTRE, t[0])) > 0.0, f"{label} faces out"
    check_exact_normal("light", LIGHT, (0.0, -1.0, 0.0))
    check_exact_normal("light (occluded)", LIGHT_UP, (0.0, 1.0, 0.0))
    check_exact_normal("front", FRONT, (0.0, 0.0, 1.0))

    for label, face in [("floor", FLOOR), ("ceiling", CEILING), ("back", BACK), ("right", RIGHT),
                        ("left", LEFT)]:
        d = planarity(face)
        if d > 1e-9:
            FINDINGS.append(
                f"{label} quad is not planar: its 4th vertex is {d:.3f} mm off the plane of the "
                f"first three (harmless: the loader splits it into two triangles along 0-2)"
            )

    blocks = {}
    for label, faces, height in [("short_block", SHORT_BLOCK, 165.0), ("tall_block", TALL_BLOCK, 330.0)]:
        top = faces[0]
        inside = centroid(top)
        inside = (inside[0], height / 2.0, inside[2])
        oriented = orient_outward(label, faces, inside)
        if oriented == faces:
            FINDINGS.append(f"{label}: all 5 faces (top + 4 sides) are given with outward normals "
                            f"(no bottom face; the blocks stand on the floor)")
        blocks[label] = oriented
    return blocks


# ---------------------------------------------------------------------------------------------
# Icosphere
# ---------------------------------------------------------------------------------------------


def icosphere(centre, radius, level, decimals=4):
    """An icosphere wound outward, vertices rounded to `decimals`; returns (vertices, faces) with
    faces as index triples into vertices."""
    phi = (1.0 + math.sqrt(5.0)) / 2.0
    verts = [(-1, phi, 0), (1, phi, 0), (-1, -phi, 0), (1, -phi, 0),
             (0, -1, phi), (0, 1, phi), (0, -1, -phi), (0, 1, -phi),
             (phi, 0, -1), (phi, 0, 1), (-phi, 0, -1), (-phi, 0, 1)]
    verts = [normalize(v) for v in verts]
    faces = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11),
             (1, 5, 9), (5, 11, 4), (11, 10, 2), (10, 7, 6), (7, 1, 8),
             (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9),
             (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    for _ in range(level):
        cache = {}

        def midpoint(a, b):
            key = (min(a, b), max(a, b))
            if key not in cache:
                cache[key] = len(verts)
                verts.append(normalize(scale(add(verts[a], verts[b]), 0.5)))
            return cache[key]

        new_faces = []
        for a, b, c in faces:
            ab, bc, ca = midpoint(a, b), midpoint(b, c), midpoint(c, a)
            new_faces += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        faces = new_faces
    assert len(faces) == 20 * 4 ** level
    assert len(verts) == 10 * 4 ** level + 2
    points = [tuple(round(centre[i] + radius * v[i], decimals) + 0.0 for i in range(3)) for v in verts]
    assert len(set(points)) == len(points), "rounding merged two vertices"
    for f in faces:
        t = [points[i] for i in f]
        n = tri_normal(t)
        assert dot(n, sub(centroid(t), centre)) > 0.0, "icosphere triangle wound inward"
        # Outward and close to radial: a flipped or sliver triangle would fail this.
        assert dot(n, normalize(sub(centroid(t), centre))) > 0.99
    return points, faces


# ---------------------------------------------------------------------------------------------
# The Stanford bunny (Stanford 3D Scanning Repository; Meshlab reconstruction, shared data)
# ---------------------------------------------------------------------------------------------

# Outside the repository (beside it, in the shared data), so it is optional: when it is missing,
# the committed cornell-bunny.obj is kept (and still validated) instead of being regenerated.
BUNNY_SOURCE = HERE.parent / "../shared/data/bunny.obj"
# What the script found in the source. Asserted whenever the source is read, so that the README,
# which states these facts, comes out the same with or without the source.
BUNNY_RECORD = dict(
    vertices=13934, triangles=27864,  # all triangles, `f v//vn v//vn v//vn`, one vn per v
    bbox_min=(-0.094508, 0.033345, -0.061643), bbox_max=(0.060801, 0.186998, 0.058628),
    degenerate=0,  # zero-area triangles in the source
    vn_agree=27864,  # triangles whose winding normal points the way of the sum of their 3 vn
    closed=True,  # every edge is shared by exactly two triangles, traversed in opposite senses
)
BUNNY_HEIGHT = 300.0  # mm
# The yaw as (cos, sin) * r with integers (exact, no libm): about -61.9 degrees. The source's
# bunny looks along -x; turned, it looks at (-0.47, 0, -0.88): a three-quarter view, its head
# towards the camera and the green wall (screen right).
BUNNY_YAW = (8, -15, 17)
BUNNY_FOOT = (278.0, 280.0)  # x, z of the centre of the bunny's footprint (bounding box)
# The point (source units) under the centre of the footprint once turned by BUNNY_YAW; it goes to
# (BUNNY_FOOT[0], 0, BUNNY_FOOT[1]). Depends on the yaw: bunny_mesh() asserts it (and says the
# right value) when the source is there.
BUNNY_PIVOT_XZ = (-0.024881, 0.015059)
BUNNY_DECIMALS = 2  # written to 0.01 mm
BUNNY_KD = (0.75, 0.72, 0.68)


def bunny_transform():
    """(scale, pivot, (cos, sin), translation) of p -> R_y(yaw) (scale (p - pivot)) + t, all
    derived from the constants above and the recorded bounding box (no source needed)."""
    lo, hi = BUNNY_RECORD["bbox_min"], BUNNY_RECORD["bbox_max"]
    s = BUNNY_HEIGHT / (hi[1] - lo[1])
    pivot = (BUNNY_PIVOT_XZ[0], lo[1], BUNNY_PIVOT_XZ[1])  # lo[1]: the lowest vertex to y = 0
    a, b, r = BUNNY_YAW
    assert a * a + b * b == r * r, BUNNY_YAW
    t = (BUNNY_FOOT[0], 0.0, BUNNY_FOOT[1])
    return s, pivot, (a / r, b / r), t


def bunny_yaw_degrees():
    return math.degrees(math.atan2(BUNNY_YAW[1], BUNNY_YAW[0]))


def read_bunny(path):
    """Parses the source OBJ (v, vn, f with v//vn or v/vt/vn corners); checks it against
    BUNNY_RECORD, including its winding; returns (positions, index triples)."""
    verts, normals, faces, face_normals = [], [], [], []
    for line in path.read_text(encoding="utf-8").splitlines():
        words = line.split()
        if not words or words[0].startswith("#"):
            continue
        key, args = words[0], words[1:]
        if key == "v":
            verts.append(tuple(float(a) for a in args[:3]))
        elif key == "vn":
            normals.append(tuple(float(a) for a in args[:3]))
        elif key == "f":
            assert len(args) == 3, f"{path}: not a triangle: {line}"
            corners = [a.split("/") for a in args]
            faces.append(tuple(int(c[0]) - 1 for c in corners))
            face_normals.append(tuple(int(c[2]) - 1 for c in corners))
        else:
            raise AssertionError(f"{path}: unexpected line {line!r}")
    rec = BUNNY_RECORD
    assert (len(verts), len(faces)) == (rec["vertices"], rec["triangles"]), (len(verts), len(faces))
    assert all(0 <= i < len(verts) for f in faces for i in f)
    bbox = (tuple(min(v[i] for v in verts) for i in range(3)),
            tuple(max(v[i] for v in verts) for i in range(3)))
    assert bbox == (rec["bbox_min"], rec["bbox_max"]), bbox

    degenerate = vn_agree = 0
    for f, fn in zip(faces, face_normals):
        t = [verts[i] for i in f]
        n = cross(sub(t[1], t[0]), sub(t[2], t[0]))
        if dot(n, n) == 0.0:
            degenerate += 1
            continue
        vn = add(add(normals[fn[0]], normals[fn[1]]), normals[fn[2]])
        vn_agree += dot(n, vn) > 0.0
    edges = {}
    for f in faces:
        for k in range(3):
            e = (f[k], f[(k + 1) % 3])
            edges[e] = edges.get(e, 0) + 1
    closed = all(c == 1 for c in edges.values()) and all((b, a) in edges for a, b in edges)
    assert (degenerate, vn_agree, closed) == (rec["degenerate"], rec["vn_agree"], rec["closed"]), (
        degenerate, vn_agree, closed)
    # Closed and consistently wound: the sign of the enclosed volume tells the side. Positive:
    # outward, as the vertex normals say.
    assert closed and signed_volume(verts, faces) > 0.0
    return verts, faces


def signed_volume(points, faces):
    """Volume enclosed by a closed mesh, positive if it is wound outward."""
    return sum(dot(points[a], cross(points[b], points[c])) for a, b, c in faces) / 6.0


def bunny_mesh(path):
    """The bunny scaled, turned and placed on the floor of the Cornell box, vertices rounded to
    BUNNY_DECIMALS, in the source's vertex and face order and winding, zero-area triangles (after
    rounding) dropped; returns (points, faces)."""
    src_points, src_faces = read_bunny(path)
    s, pivot, (c, sn), t = bunny_transform()

    def place(p):
        x, y, z = scale(sub(p, pivot), s)
        return (t[0] + c * x + sn * z, t[1] + y, t[2] - sn * x + c * z)

    exact = [place(p) for p in src_points]
    # The pivot centres the footprint (to the 1e-6 of BUNNY_PIVOT_XZ's digits).
    xs, zs = [p[0] for p in src_points], [p[2] for p in src_points]
    turned_x = [c * x + sn * z for x, z in zip(xs, zs)]
    turned_z = [-sn * x + c * z for x, z in zip(xs, zs)]
    mx, mz = (min(turned_x) + max(turned_x)) / 2.0, (min(turned_z) + max(turned_z)) / 2.0
    ideal = (round(c * mx - sn * mz, 6) + 0.0, round(sn * mx + c * mz, 6) + 0.0)
    assert ideal == BUNNY_PIVOT_XZ, f"set BUNNY_PIVOT_XZ = {ideal} (for the yaw {BUNNY_YAW})"
    points = [tuple(round(q, BUNNY_DECIMALS) + 0.0 for q in p) for p in exact]
    assert len(set(points)) == len(points), "rounding merged two vertices"
    faces = []
    for f in src_faces:
        n = cross(sub(points[f[1]], points[f[0]]), sub(points[f[2]], points[f[0]]))
        if dot(n, n) == 0.0:
            continue
        # Rounding moved no vertex far enough to turn a triangle over.
        n0 = cross(sub(exact[f[1]], exact[f[0]]), sub(exact[f[2]], exact[f[0]]))
        assert dot(normalize(n), normalize(n0)) > 0.5, f"rounding tilts triangle {f}"
        faces.append(f)
    return points, faces


def check_bunny(scene, toml, tris):
    """The bunny (as written) stands on the floor, clear of the walls and the light, 300 mm
    tall, wound outward; the camera sees it. Works on the parsed-back text, so it checks the
    committed OBJ as well when the source is missing."""
    bunny = [t for m, t in tris if m == "bunny"]
    pts = [p for t in bunny for p in t]
    lo = tuple(min(p[i] for p in pts) for i in range(3))
    hi = tuple(max(p[i] for p in pts) for i in range(3))
    assert lo[1] == 0.0, f"the bunny does not stand on the floor: lowest y {lo[1]}"
    assert abs(hi[1] - BUNNY_HEIGHT) <= 0.01, hi[1]
    assert lo[0] > 50.0 and hi[0] < 549.6 - 50.0 and lo[2] > 50.0 and hi[2] < 559.2 - 50.0, (lo, hi)
    assert hi[1] < 548.7 - 100.0
    mid = tuple((lo[i] + hi[i]) / 2.0 for i in range(3))
    assert abs(mid[0] - BUNNY_FOOT[0]) < 0.02 and abs(mid[2] - BUNNY_FOOT[1]) < 0.02, mid
    # Outward winding: closed in the source, so the divergence theorem applies to the volume
    # (dropped zero-area triangles would change nothing); it must be positive.
    volume = sum(dot(t[0], cross(t[1], t[2])) for t in bunny) / 6.0
    assert volume > 0.0, "the bunny is wound inward"
    outward = sum(dot(tri_normal(t), sub(centroid(t), mid)) > 0.0 for t in bunny)
    pos, f, r, u, tan_half, aspect = camera_frame(toml["camera"])
    for target in [mid, (mid[0], hi[1] * 0.3, mid[2])]:
        hit = first_hit(pos, normalize(sub(target, pos)), tris)
        assert hit is not None and hit[1] == "bunny", f"the camera misses the bunny at {target}"
    return [
        f"bunny: {len(bunny)} triangles ({BUNNY_RECORD['triangles'] - len(bunny)} zero-area "
        f"dropped), bounding box {fmt_vec(lo)} .. {fmt_vec(hi)} mm, volume "
        f"{volume / 1e6:.3f} litres (positive: wound outward); {outward} of {len(bunny)} "
        f"normals point away from the box centre",
    ]


# ---------------------------------------------------------------------------------------------
# Geometry: two rooms joined by a door standing ajar (mm)
# ---------------------------------------------------------------------------------------------

# Both rooms span x in [0, 600] and y in [0, 500]; the front room (camera) is z in [0, 600], the
# dividing wall z in [600, 620], the back room (light) z in [620, 1220].
AJAR_W, AJAR_H, AJAR_D = 600.0, 500.0, 1220.0
AJAR_WALL = (600.0, 620.0)  # the dividing wall's front and back face (20 mm thick)
AJAR_DOORWAY = (225.0, 375.0, 350.0)  # x0, x1 and height of the doorway: 150 x 350, centred
AJAR_LAP = 1.0  # faces meeting another surface reach 1 mm into the solid behind it: no cracks
DOOR_ANGLE = 6.0  # degrees open, swung into the back room
DOOR_THICKNESS = 20.0
DOOR_OVERLAP = 15.0  # the door covers the doorway with 15 mm to spare at both sides and the top
DOOR_EMBED = 1.0  # the hinge line and the door's bottom lie 1 mm inside the wall and the floor
AJAR_LIGHT_Y = 495.0  # 5 mm below the ceiling
AJAR_LIGHT_XZ = ((225.0, 845.0), (375.0, 995.0))  # 150 x 150, centred on the back room
AJAR_LIGHT_KE = (1600.0, 1600.0, 1600.0)


def axis_quad(label, axis, c, lo, hi, sign):
    """The rectangle where coordinate `axis` is `c` and the other two coordinates (in increasing
    axis order) run from `lo` to `hi`, wound so that its normal is exactly sign * e_axis."""
    a, b = [i for i in range(3) if i != axis]

    def point(pa, pb):
        p = [0.0, 0.0, 0.0]
        p[axis], p[a], p[b] = c, pa, pb
        return tuple(x + 0.0 for x in p)

    face = [point(lo[0], lo[1]), point(hi[0], lo[1]), point(hi[0], hi[1]), point(lo[0], hi[1])]
    normal = tuple(float(sign) if i == axis else 0.0 for i in range(3))
    if dot(tri_normal(face[:3]), normal) < 0.0:
        face = reversed_face(face)
    check_exact_normal(label, face, normal)
    return face


def ajar_door_geometry():
    """Walls, dividing wall, door and light of `ajar-door`, every winding asserted; returns the
    objects [(name, material, faces)] and the door's measurements."""
    w, h, d, o = AJAR_W, AJAR_H, AJAR_D, AJAR_LAP
    z0, z1 = AJAR_WALL
    x0, x1, top = AJAR_DOORWAY
    objects = []

    # The shell around both rooms, normals inward; each face runs 1 mm past the others.
    shell = [
        ("floor", "floor", axis_quad("floor", 1, 0.0, (-o, -o), (w + o, d + o), 1)),
        ("ceiling", "white", axis_quad("ceiling", 1, h, (-o, -o), (w + o, d + o), -1)),
        ("right", "white", axis_quad("right", 0, 0.0, (-o, -o), (h + o, d + o), 1)),
        ("left", "white", axis_quad("left", 0, w, (-o, -o), (h + o, d + o), -1)),
        ("front", "white", axis_quad("front", 2, 0.0, (-o, -o), (w + o, h + o), 1)),
        ("back", "white", axis_quad("back", 2, d, (-o, -o), (w + o, h + o), -1)),
    ]
    objects += [(name, mat, [face]) for name, mat, face in shell]

    # The dividing wall: a 20 mm solid with the doorway cut out. Each side is three quads (left of
    # the doorway, right of it, the lintel above it), the doorway has two jambs and a head. Faces
    # reach 1 mm into the shell and into each other's solid at the doorway's top corners.
    divider = []
    for z, sign, side in [(z0, -1, "front"), (z1, 1, "back")]:
        divider += [
            axis_quad(f"divider {side} (x < {x0:g})", 2, z, (-o, -o), (x0, h + o), sign),
            axis_quad(f"divider {side} (x > {x1:g})", 2, z, (x1, -o), (w + o, h + o), sign),
            axis_quad(f"divider {side} (lintel)", 2, z, (x0, top), (x1, h + o), sign),
        ]
    divider += [
        axis_quad("jamb (hinge side)", 0, x0, (-o, z0), (top + o, z1), 1),
        axis_quad("jamb (strike side)", 0, x1, (-o, z0), (top + o, z1), -1),
        axis_quad("doorway head", 1, top, (x0 - o, z0), (x1 + o, z1), -1),
    ]
    objects.append(("divider", "white", divider))

    # The door: a slab on the back-room side of the wall, larger than the doorway, hinged about
    # the vertical line (hx, hz) and swung DOOR_ANGLE into the back room. Local coordinates:
    # u across the door (0 = hinge edge), v through it (0 = the side facing the wall).
    th = math.radians(DOOR_ANGLE)
    c, s = math.cos(th), math.sin(th)
    hx, hz = x0 - DOOR_OVERLAP, z1 - DOOR_EMBED
    dw, dt = (x1 - x0) + 2.0 * DOOR_OVERLAP, DOOR_THICKNESS
    y0, y1 = -DOOR_EMBED, top + DOOR_OVERLAP
    e_u, e_v = (c, 0.0, s), (-s, 0.0, c)

    def p(u, v, y):
        return (round(hx + u * c - v * s, 4) + 0.0, y, round(hz + u * s + v * c, 4) + 0.0)

    door_faces = [
        ("wall side", [p(0, 0, y0), p(dw, 0, y0), p(dw, 0, y1), p(0, 0, y1)], scale(e_v, -1.0)),
        ("room side", [p(0, dt, y0), p(dw, dt, y0), p(dw, dt, y1), p(0, dt, y1)], e_v),
        ("hinge edge", [p(0, 0, y0), p(0, dt, y0), p(0, dt, y1), p(0, 0, y1)], scale(e_u, -1.0)),
        ("free edge", [p(dw, 0, y0), p(dw, dt, y0), p(dw, dt, y1), p(dw, 0, y1)], e_u),
        ("bottom", [p(0, 0, y0), p(dw, 0, y0), p(dw, dt, y0), p(0, dt, y0)], (0.0, -1.0, 0.0)),
        ("top", [p(0, 0, y1), p(dw, 0, y1), p(dw, dt, y1), p(0, dt, y1)], (0.0, 1.0, 0.0)),
    ]
    door_centre = centroid([p(u, v, y) for u in (0, dw) for v in (0, dt) for y in (y0, y1)])
    door = []
    for label, face, normal in door_faces:
        if dot(tri_normal(face[:3]), normal) < 0.0:
            face = reversed_face(face)
        check_facing(f"door {label}", face, normal, min_cos=1.0 - 1e-9)
        for t in triangles_of(face):
            assert dot(tri_normal(t), sub(centroid(face), door_centre)) > 0.0, label
        assert planarity(face) < 1e-3, (label, planarity(face))  # vertices rounded to 0.1 um
        door.append(face)
    objects.append(("door", "door", door))

    light = axis_quad("light", 1, AJAR_LIGHT_Y, AJAR_LIGHT_XZ[0], AJAR_LIGHT_XZ[1], -1)
    objects.append(("light", "light", [light]))

    # Where the door sits. The wall side of the door leaves the wall's back face at x = seal_x,
    # over the wall beside the doorway, so the wedge between door and wall is closed at the hinge
    # and open at the free edge (and along the top, above the lintel).
    corners = [q for f in door for q in f]
    seal_x = hx + DOOR_EMBED / s * c
    assert hx < seal_x < x0 - 1.0, seal_x
    assert min(q[2] for q in corners) >= hz and max(q[2] for q in corners) < 700.0
    assert min(q[0] for q in corners) > 100.0 and max(q[0] for q in corners) < w - 100.0
    assert y1 < h - 100.0
    # The narrowest part of the gap: from the strike-side corner of the doorway (x1, z1) to the
    # plane of the door's wall side; and the free edge's distance from the wall.
    gap_jamb = dot(sub((x1, 0.0, z1), (hx, 0.0, hz)), scale(e_v, -1.0))
    gap_edge = hz + dw * s - z1
    assert 5.0 < gap_jamb < gap_edge < 30.0, (gap_jamb, gap_edge)
    assert abs(gap_jamb - ((x1 - hx) * s - DOOR_EMBED * c)) < 1e-9
    door_size = (dw, y1 - y0, dt)
    return objects, dict(angle=DOOR_ANGLE, gap_jamb=gap_jamb, gap_edge=gap_edge, seal_x=seal_x,
                         hinge=(hx, hz), door_size=door_size, door_centre=door_centre)


# ---------------------------------------------------------------------------------------------
# Scene description and writers
# ---------------------------------------------------------------------------------------------

WHITE = (0.725, 0.71, 0.68)
RED = (0.63, 0.065, 0.05)
GREEN = (0.14, 0.45, 0.091)
LIGHT_KE = (18.387, 13.9873, 6.75357)
BLACK = (0.0, 0.0, 0.0)


def clean(v, digits=12):
    """Removes binary noise from products such as 0.3 * 0.725 = 0.21749999999999997."""
    return tuple(round(c, digits) + 0.0 for c in v)


def lambert(kd):
    return [("Kd", kd), ("illum", 1)]


def emitter(kd, ke):
    return [("Kd", kd), ("Ke", ke), ("illum", 1)]


def phong(kd, ks, ns):
    assert max(kd[i] + ks[i] for i in range(3)) <= 1.0
    return [("Kd", kd), ("Ks", ks), ("Ns", ns), ("illum", 2)]


def mirror(ks):
    return [("Kd", BLACK), ("Ks", ks), ("illum", 3)]


def glass(ni):
    return [("Kd", BLACK), ("Ni", ni), ("illum", 7)]


CORNELL_CAMERA = dict(position=(278.0, 273.0, -800.0), look_at=(278.0, 273.0, 0.0),
                      up=(0.0, 1.0, 0.0), fov=39.3077, width=256, height=256)
CLOSED_CAMERA = dict(position=(278.0, 273.0, 10.0), look_at=(278.0, 273.0, 100.0),
                     up=(0.0, 1.0, 0.0), fov=60.0, width=256, height=256)
FURNACE_CAMERA = dict(position=(0.0, 0.0, 0.0), look_at=(0.0, 0.0, 1.0),
                      up=(0.0, 1.0, 0.0), fov=90.0, width=64, height=64)
AJAR_CAMERA = dict(position=(100.0, 300.0, 40.0), look_at=(300.0, 130.0, 610.0),
                   up=(0.0, 1.0, 0.0), fov=50.0, width=256, height=256)


class Scene:
    def __init__(self, name, comment, purpose, camera, closed=False, subdir=None):
        self.name = name
        self.dir = f"{subdir}/{name}" if subdir else name  # relative to scenes/
        self.skipped = {"degenerate": 0, "sliver": 0, "duplicate": 0}  # the loader must drop
        self.comment = comment  # one line, top of scene.toml
        self.purpose = purpose  # for the README
        self.camera = camera
        self.closed = closed
        self.point_lights = []  # (position, intensity)
        self.render = []  # optional [render] defaults: (key, TOML value text)
        self.materials = {}  # name -> [(key, value)], in insertion order
        self.objects = []  # (object name, material name, faces); a face is a list of points
        self.meshes = []  # (object name, material name, points, index triples)
        self.probes = []  # further origins for the closure check (closed scenes)
        self.check = None  # optional scene-specific check: f(scene, toml, tris) -> report lines
        self.report = []  # what that check measured; printed, not written anywhere
        self.committed_obj = None  # the OBJ text kept as committed (its source is missing)

    def material(self, name, statements):
        assert self.materials.get(name, statements) == statements, name
        self.materials[name] = statements

    def add(self, obj, mat, faces):
        assert mat in self.materials, mat
        self.objects.append((obj, mat, [list(f) for f in faces]))

    def add_mesh(self, obj, mat, points, faces):
        assert mat in self.materials, mat
        self.meshes.append((obj, mat, points, faces))

    def all_triangles(self):
        """(object, material, triangle) for every triangle the loader will see, in file order."""
        out = []
        for obj, mat, faces in self.objects:
            for f in faces:
                out += [(obj, mat, t) for t in triangles_of(f)]
        for obj, mat, points, faces in self.meshes:
            out += [(obj, mat, tuple(points[i] for i in f)) for f in faces]
        return out

    def emissive(self, mat):
        return any(k == "Ke" and max(v) > 0.0 for k, v in self.materials[mat])

    # -- writers ------------------------------------------------------------------------------

    def scene_toml(self):
        c = self.camera
        lines = [
            f"# {self.comment}",
            "# Generated by scenes/make_scenes.py: edit that script, not this file.",
            f'mesh = "{self.name}.obj"',
            "",
            "[camera]",
            f"position = {toml_vec(c['position'])}",
            f"look_at = {toml_vec(c['look_at'])}",
            f"up = {toml_vec(c['up'])}",
            f"fov = {fmt(c['fov'])}",
            f"width = {int(c['width'])}",
            f"height = {int(c['height'])}",
        ]
        if self.render:
            lines += ["", "[render]"] + [f"{k} = {v}" for k, v in self.render]
        for pos, intensity in self.point_lights:
            lines += ["", "[[point_light]]", f"position = {toml_vec(pos)}",
                      f"intensity = {toml_vec(intensity)}"]
        return "\n".join(lines) + "\n"

    def obj(self):
        if self.committed_obj is not None:
            return self.committed_obj
        lines = [f"mtllib {self.name}.mtl"]
        base = 0
        for obj, mat, faces in self.objects:
            index = {}
            verts = []
            idx_faces = []
            for f in faces:
                ids = []
                for p in f:
                    if p not in index:
                        index[p] = len(verts)
                        verts.append(p)
                    ids.append(index[p])
                idx_faces.append(ids)
            base = self._emit_object(lines, obj, mat, verts, idx_faces, base)
        for obj, mat, points, faces in self.meshes:
            base = self._emit_object(lines, obj, mat, points, faces, base)
        return "\n".join(lines) + "\n"

    @staticmethod
    def _emit_object(lines, obj, mat, verts, faces, base):
        lines += ["", f"o {obj}", f"usemtl {mat}"]
        lines += [f"v {fmt_vec(p)}" for p in verts]
        lines += ["f " + " ".join(str(base + i + 1) for i in f) for f in faces]
        return base + len(verts)

    def mtl(self):
        used = []
        if self.committed_obj is not None:
            mats = [ln.split()[1] for ln in self.committed_obj.splitlines()
                    if ln.startswith("usemtl ")]
        else:
            mats = [mat for obj, mat, *_ in self.objects + self.meshes]
        for mat in mats:
            if mat not in used:
                used.append(mat)
        out = []
        for mat in used:
            out.append(f"newmtl {mat}")
            for key, value in self.materials[mat]:
                if key == "illum":
                    out.append(f"illum {int(value)}")
                elif isinstance(value, tuple):
                    out.append(f"{key} {fmt_vec(value)}")
                else:
                    out.append(f"{key} {fmt(value)}")
            out.append("")
        return "\n".join(out)

    def files(self):
        return {
            f"{self.dir}/scene.toml": self.scene_toml(),
            f"{self.dir}/{self.name}.obj": self.obj(),
            f"{self.dir}/{self.name}.mtl": self.mtl(),
        }


# ---------------------------------------------------------------------------------------------
# The scenes
# ---------------------------------------------------------------------------------------------

BLOCKS = verify_cornell_data()
FINDINGS.append(
    f"bunny.obj (Stanford bunny, shared data): {BUNNY_RECORD['vertices']} vertices, "
    f"{BUNNY_RECORD['triangles']} triangles (`f v//vn`), {BUNNY_RECORD['degenerate']} of zero "
    f"area; closed (every edge shared by two triangles in opposite senses) and wound outward: "
    f"the winding normal normalize((v1 - v0) x (v2 - v0)) of {BUNNY_RECORD['vn_agree']} of its "
    f"{BUNNY_RECORD['triangles']} triangles points the way of the sum of their three vertex "
    f"normals, and the enclosed volume is positive. `cornell-bunny` keeps that winding (and "
    f"drops the normals)")
AJAR_GEOMETRY = ajar_door_geometry()


def cornell_materials(scene):
    scene.material("white", lambert(WHITE))
    scene.material("red", lambert(RED))
    scene.material("green", lambert(GREEN))


def cornell_base(scene, blocks=True, light=LIGHT, front=False, area_light=True, glossy=None):
    """Walls (+ light, blocks, front wall) of the Cornell box. `glossy`: material name used for
    the back wall and the blocks."""
    cornell_materials(scene)
    if area_light:
        scene.material("light", emitter(BLACK, LIGHT_KE))
    scene.add("floor", "white", [FLOOR])
    scene.add("ceiling", "white", [CEILING])
    scene.add("back", glossy or "white", [BACK])
    scene.add("right", "green", [RIGHT])
    scene.add("left", "red", [LEFT])
    if front:
        scene.add("front", "white", [FRONT])
    if area_light:
        scene.add("light", "light", [light])
    if blocks:
        scene.add("short_block", glossy or "white", BLOCKS["short_block"])
        scene.add("tall_block", glossy or "white", BLOCKS["tall_block"])


def make_scenes():
    scenes = []

    s = Scene("cornell-box",
              "Cornell box (Cornell data, mm): diffuse walls and blocks, one area light facing "
              "down, open front.",
              "The classic Cornell box: Lambert walls and blocks, one area light, open front "
              "(gathering samples escape through it). The baseline scene.",
              CORNELL_CAMERA)
    cornell_base(s)
    # The default render (`wisp` with no arguments renders this scene, built into the binary):
    # the best method, for about ten seconds. Here that is the VPL sum with its geometry term
    # bounded and the clipped part recovered by Kollig-Keller compensation (unbiased): about
    # half the path tracer's error at equal time (docs/performance.md, "Equal time against Mitsuba 3").
    s.render = [("method", '"vpl"'), ("glimit", "30.0"), ("compensate", "true"),
                ("time", "10.0")]
    scenes.append(s)

    # A ceiling of 1,000 small lights: the many-light case of the light tree (issue 13).
    cols, rows, side = 40, 25, 6.0
    ke = clean(scale(LIGHT_KE, quad_area(LIGHT) / (cols * rows * side * side)), 6)
    s = Scene("cornell-many-lights",
              f"Cornell box whose light is a ceiling of {cols * rows} squares of {side:g} mm, of "
              f"the original light's total power.",
              f"The Cornell box with its one light replaced by a {cols} x {rows} grid of "
              f"{cols * rows:,} square lights ({side:g} mm, 0.1 mm below the ceiling, facing down) "
              f"spread over the whole ceiling, Ke scaled so that their total power is the "
              f"original light's: many small emitters (light tree, direct light sampling).",
              CORNELL_CAMERA)
    cornell_base(s, area_light=False)
    s.material("light", emitter(BLACK, ke))
    lights = []
    for i in range(cols):
        for j in range(rows):
            x = 20.0 + (556.0 - 40.0) * (i + 0.5) / cols
            z = 20.0 + (559.2 - 40.0) * (j + 0.5) / rows
            lights.append(ceiling_light((round(x, 3), round(z, 3)), side))
    s.add("light", "light", lights)
    # The path tracer measured best here at 6 and 30 s, ahead of the compensated VPL sum and of
    # the light tree over VPLs (docs/performance.md, "Throughput and scaling").
    s.render = [("method", '"pt"'), ("time", "10.0")]
    scenes.append(s)

    s = Scene("cornell-empty",
              "Cornell box without the blocks: five diffuse walls and the area light, open front.",
              "The Cornell box without the blocks: the simplest diffuse scene, almost no "
              "occlusion.",
              CORNELL_CAMERA)
    cornell_base(s, blocks=False)
    scenes.append(s)

    for name, ns in [("cornell-glossy", 500.0), ("cornell-glossy-50", 50.0)]:
        s = Scene(name,
                  f"Cornell box with modified Phong (Kd 0.3 white, Ks 0.4 white, Ns {ns:g}) blocks "
                  f"and back wall: glossy VPLs.",
                  f"Cornell box whose blocks and back wall are modified Phong, Kd = 0.3 white, "
                  f"Ks = 0.4 white, Ns {ns:g}: glossy VPLs (`w_in`), Phong sampling.",
                  CORNELL_CAMERA)
        s.material("glossy", phong(clean(scale(WHITE, 0.3)), clean(scale(WHITE, 0.4)), ns))
        cornell_base(s, glossy="glossy")
        if name == "cornell-glossy":
            # Measured (docs/performance.md, "Spike remedies"): the compensated bound has the lowest error
            # at 6 s among the unbiased methods (6.9e-3 against the path tracer's 8.5e-3) and
            # the lowest of all at 30 s; wis-step is lower at 1 and 6 s, but biased.
            s.render = [("method", '"vpl"'), ("glimit", "30.0"), ("compensate", "true")]
        scenes.append(s)

    s = Scene("cornell-caustic",
              "Empty Cornell box with a glass and a mirror icosphere on the floor: caustics "
              "and Dirac chains.",
              "The empty Cornell box with a glass icosphere (Ni 1.5) and a mirror icosphere (Ks "
              "0.95), radius 90 mm, on the floor: caustics, light paths through Dirac surfaces.",
              CORNELL_CAMERA)
    cornell_base(s, blocks=False)
    s.material("glass", glass(1.5))
    s.material("mirror", mirror((0.95, 0.95, 0.95)))
    radius, level = 90.0, 4
    spheres = [("glass_sphere", "glass", (370.0, radius, 260.0)),
               ("mirror_sphere", "mirror", (180.0, radius, 380.0))]
    assert length(sub(spheres[0][2], spheres[1][2])) > 2.0 * radius + 10.0
    for obj, mat, c in spheres:
        points, faces = icosphere(c, radius, level)
        ys = [p[1] for p in points]
        assert min(ys) == 0.0, f"{obj} does not rest on the floor: lowest y {min(ys)}"
        # Clear of the walls (innermost wall planes: x 0 and 549.6, z 559.2, ceiling 548.8)
        # and of the open front (z 0).
        assert min(p[0] for p in points) > 10.0 and max(p[0] for p in points) < 549.6 - 10.0
        assert min(p[2] for p in points) > 10.0 and max(p[2] for p in points) < 559.2 - 10.0
        s.add_mesh(obj, mat, points, faces)
    scenes.append(s)

    s = Scene("cornell-bunny",
              "Empty Cornell box with the Stanford bunny (27,864 triangles, 300 mm tall) on the "
              "floor.",
              "The empty Cornell box with the Stanford bunny (Stanford 3D Scanning Repository), "
              "Lambert, 300 mm tall, on the floor: a dense mesh of small triangles (acceleration "
              "structure, VPL shadow rays), curved self-occluding surfaces.",
              CORNELL_CAMERA)
    cornell_base(s, blocks=False)
    s.material("bunny", lambert(BUNNY_KD))
    s.check = check_bunny
    committed = HERE / s.name / f"{s.name}.obj"
    if BUNNY_SOURCE.exists():
        s.add_mesh("bunny", "bunny", *bunny_mesh(BUNNY_SOURCE))
        scenes.append(s)
    elif committed.exists():
        NOTES.append(f"{BUNNY_SOURCE} not found: {s.name}/{committed.name} is not regenerated; "
                     f"the committed file is validated and kept")
        s.committed_obj = committed.read_text(encoding="utf-8")
        scenes.append(s)
    else:
        NOTES.append(f"{BUNNY_SOURCE} not found and no {s.name}/{committed.name} committed: "
                     f"{s.name} skipped")

    s = Scene("cornell-occluded",
              "Cornell box whose one-sided light hangs 10 mm below the ceiling facing up: lit "
              "only via the ceiling.",
              "The Cornell box with the light 10 mm below the ceiling, facing up (black "
              "underneath): the room is lit only by light escaping the 10 mm gap after bouncing "
              "off the ceiling. No point below the light receives direct light (it sees the light's "
              "black back); only the ceiling above it does.",
              CORNELL_CAMERA)
    cornell_base(s, light=LIGHT_UP)
    # Lit through a gap: the VPL sum wins here at every budget (docs/performance.md, "Equal time against Mitsuba 3"); the bound
    # on G with compensation gives bounded noise without the darkening of a clamp.
    s.render = [("method", '"vpl"'), ("glimit", "30.0"), ("compensate", "true")]
    scenes.append(s)

    s = Scene("cornell-closed",
              "Cornell box closed by a white front wall at z = 0, camera inside: nothing escapes.",
              "The Cornell box (with blocks and area light) closed by a white front wall at "
              "z = 0, camera inside at z = 10: no gathering sample escapes.",
              CLOSED_CAMERA, closed=True)
    cornell_base(s, front=True)
    scenes.append(s)

    s = Scene("cornell-closed-point",
              "Closed empty Cornell box lit only by an isotropic point light; no emissive "
              "triangles.",
              "The closed Cornell box without blocks and without the area light, lit by a point "
              "light of 1e5 W/sr at the centre: m(x) = 1 everywhere, so full-path WIS must "
              "converge to `pt` here (docs/design.md 6.2a).",
              CLOSED_CAMERA, closed=True)
    cornell_base(s, blocks=False, front=True, area_light=False)
    s.point_lights.append(((278.0, 274.4, 279.6), (100000.0, 100000.0, 100000.0)))
    scenes.append(s)

    for name, a in [("furnace", 0.5), ("furnace-0.9", 0.9)]:
        scenes.append(furnace(name, a))

    s = Scene("ajar-door",
              "Two rooms joined by a doorway whose door stands 6 degrees ajar; the only light "
              "is in the back room, the camera in the front room.",
              f"Two closed rooms (600 x 500 x 600 mm each) joined by a 150 x 350 doorway in a "
              f"20 mm wall, its door (a 20 mm slab on the back-room side) "
              f"{AJAR_GEOMETRY[1]['angle']:g} degrees ajar, leaving a {AJAR_GEOMETRY[1]['gap_jamb']:.0f} mm wedge-shaped gap. "
              f"The only light (150 x 150, Ke {AJAR_LIGHT_KE[0]:g}, facing down; bright enough that the image mean is near the Cornell box's) is on the back room's ceiling: most "
              f"VPLs land where the camera cannot see, and the visible room is lit only through "
              f"the gap (Veach's door ajar; occlusion remedies of VPL rendering).",
              AJAR_CAMERA, closed=True)
    s.material("white", lambert((0.7, 0.7, 0.7)))
    s.material("floor", lambert((0.6, 0.5, 0.4)))
    s.material("door", lambert((0.5, 0.3, 0.2)))
    s.material("light", emitter(BLACK, AJAR_LIGHT_KE))
    for obj, mat, faces in AJAR_GEOMETRY[0]:
        s.add(obj, mat, faces)
    # Closure probes: both rooms, the doorway, the wedge between door and wall (near the free
    # edge, 0.3 mm from the wall next to the hinge, above the door) and just below the light.
    s.probes = [(300.0, 250.0, 300.0), (300.0, 250.0, 920.0), (300.0, 175.0, 610.0),
                (370.0, 200.0, 625.0), (380.0, 0.5, 625.0), (226.0, 100.0, 620.3),
                (300.0, 420.0, 623.0), (300.0, 494.0, 920.0), (230.0, 494.0, 850.0),
                (370.0, 494.0, 990.0)]
    s.check = check_ajar_door
    # Most light paths die in the back room: oversample them and keep the VPLs the camera sees
    # (and bound G with compensation, as in cornell-occluded; a clamp darkens this scene by 8%).
    s.render = [("method", '"vpl"'), ("oversample", "64"), ("glimit", "100.0"),
                ("compensate", "true")]
    scenes.append(s)
    return scenes + make_stiff_scenes()


def quad_area(face):
    return sum(0.5 * length(cross(sub(t[1], t[0]), sub(t[2], t[0]))) for t in triangles_of(face))


def ceiling_light(centre, side, y=548.7):
    """A square light of the given side centred at (centre[0], y, centre[1]), facing down."""
    (cx, cz), h = centre, side / 2.0
    face = [(cx + h, y, cz - h), (cx + h, y, cz + h), (cx - h, y, cz + h), (cx - h, y, cz - h)]
    check_facing("light", face, (0, -1, 0), min_cos=1.0 - 1e-12)
    return face


def make_stiff_scenes():
    """The stiff set of docs/design.md section 9, under scenes/stiff/. Cases that are transformations
    of another scene (Le x 1e-10 and 1e10, geometry x 1e-3 and 1e4, no emitter) are generated
    in tests/stiff.rs instead."""
    scenes = []
    stiff = "stiff"

    s = Scene("crease",
              "Crease: two perpendicular planes meeting along the x axis, lit by a small light "
              "above; metres.",
              "Two perpendicular Lambert planes (albedo 0.8, 2 m x 2 m) meeting in a crease along "
              "the x axis, a 0.2 m light 1.5 m above the floor facing down, the camera looking "
              "into the crease: VPLs arbitrarily close to receivers on the other plane "
              "(corner spikes, docs/design.md 6.1).",
              dict(position=(0.0, 0.6, 2.5), look_at=(0.0, 0.2, 0.0), up=(0.0, 1.0, 0.0),
                   fov=50.0, width=64, height=64), subdir=stiff)
    s.material("white", lambert((0.8, 0.8, 0.8)))
    s.material("light", emitter(BLACK, (10.0, 10.0, 10.0)))
    floor = [(-1.0, 0.0, 0.0), (-1.0, 0.0, 2.0), (1.0, 0.0, 2.0), (1.0, 0.0, 0.0)]
    wall = [(-1.0, 0.0, 0.0), (1.0, 0.0, 0.0), (1.0, 2.0, 0.0), (-1.0, 2.0, 0.0)]
    check_exact_normal("crease floor", floor, (0.0, 1.0, 0.0))
    check_exact_normal("crease wall", wall, (0.0, 0.0, 1.0))
    s.add("floor", "white", [floor])
    s.add("wall", "white", [wall])
    light = [(0.1, 1.5, 0.9), (0.1, 1.5, 1.1), (-0.1, 1.5, 1.1), (-0.1, 1.5, 0.9)]
    check_exact_normal("crease light", light, (0.0, -1.0, 0.0))
    s.add("light", "light", [light])
    scenes.append(s)

    # The Cornell box's five walls, for the tiny light's "1e-6 of the box's area".
    box_area = sum(quad_area(f) for f in (FLOOR, CEILING, BACK, RIGHT, LEFT))
    side = math.sqrt(1e-6 * box_area)
    ke = clean(scale(LIGHT_KE, quad_area(LIGHT) / (side * side)), 6)
    s = Scene("tiny-light",
              f"Cornell box whose light is a {side:.2f} mm square (1e-6 of the box's area) of "
              f"the same power.",
              f"The Cornell box with its light shrunk to a {side:.3f} mm square, 1e-6 of the "
              f"walls' area, with Ke scaled by {quad_area(LIGHT) / side ** 2:.4g} so that its "
              f"power is unchanged: a nearly point-like area light, Le ~ {ke[0]:.3g}.",
              CORNELL_CAMERA, subdir=stiff)
    cornell_base(s, area_light=False)
    s.material("light", emitter(BLACK, ke))
    s.add("light", "light", [ceiling_light((278.0, 279.5), side)])
    scenes.append(s)

    big = 1e5
    s = Scene("huge-light",
              "Cornell box without a ceiling under a 100 m x 100 m light (Le 1) just above the "
              "walls.",
              "The Cornell box without its ceiling and its small light, under a square light of "
              "side 100 m (Le = 1) 1 mm above the walls, facing down: almost every light path "
              "starts far from the box and never reaches it; NEE samples a light 3e4 times the "
              "box's size.",
              CORNELL_CAMERA, subdir=stiff)
    cornell_materials(s)
    s.material("sky", emitter(BLACK, (1.0, 1.0, 1.0)))
    s.add("floor", "white", [FLOOR])
    s.add("back", "white", [BACK])
    s.add("right", "green", [RIGHT])
    s.add("left", "red", [LEFT])
    s.add("short_block", "white", BLOCKS["short_block"])
    s.add("tall_block", "white", BLOCKS["tall_block"])
    s.add("sky", "sky", [ceiling_light((278.0, 279.6), big, y=549.8)])
    scenes.append(s)

    s = Scene("light-away",
              "Cornell box whose light hangs below the floor, facing down: no light reaches "
              "anything.",
              "The Cornell box with its light 10 mm below the floor, facing down and away from "
              "everything: every light path escapes, no VPL is stored, and every pixel must be "
              "exactly 0 (the light's back is black).",
              CORNELL_CAMERA, subdir=stiff)
    cornell_base(s, area_light=False)
    s.material("light", emitter(BLACK, LIGHT_KE))
    s.add("light", "light", [ceiling_light((278.0, 279.5), 100.0, y=-10.0)])
    scenes.append(s)

    s = Scene("black",
              "Cornell box with albedo 0 everywhere: only the light itself is visible.",
              "The Cornell box with Kd = 0 on every surface: no light is reflected, so every "
              "pixel that does not see the light is exactly 0; VPLs carry power but reflect none.",
              CORNELL_CAMERA, subdir=stiff)
    s.material("black", lambert(BLACK))
    s.material("light", emitter(BLACK, LIGHT_KE))
    for obj, face in [("floor", FLOOR), ("ceiling", CEILING), ("back", BACK),
                      ("right", RIGHT), ("left", LEFT)]:
        s.add(obj, "black", [face])
    s.add("light", "light", [LIGHT])
    s.add("short_block", "black", BLOCKS["short_block"])
    s.add("tall_block", "black", BLOCKS["tall_block"])
    scenes.append(s)

    s = Scene("grazing",
              "Empty Cornell box seen by a camera 0.01 mm above the floor, looking along it.",
              "The empty Cornell box seen from 0.01 mm above the floor, looking along it: the "
              "floor is hit at angles down to 1e-5 rad. It is lit directly everywhere, so a "
              "black floor pixel is self-intersection (acne).",
              dict(position=(278.0, 0.01, 20.0), look_at=(278.0, 0.01, 559.2),
                   up=(0.0, 1.0, 0.0), fov=60.0, width=64, height=64), subdir=stiff)
    cornell_base(s, blocks=False)
    scenes.append(s)

    s = Scene("degenerate",
              "Empty Cornell box plus triangles the loader must drop: zero-area, slivers and "
              "duplicates.",
              "The empty Cornell box followed by an object of triangles the loader drops and "
              "counts: 3 of zero area (repeated or collinear vertices), 2 slivers (height 3.3e-6 "
              "of the longest edge) and 4 duplicates of the floor (same and reversed winding). "
              "It must render exactly like `cornell-empty`.",
              CORNELL_CAMERA, subdir=stiff)
    cornell_base(s, blocks=False)
    a, b, c = (100.0, 100.0, 100.0), (400.0, 100.0, 300.0), (250.0, 100.0, 200.0)
    # Heights of 2^-10 mm over a 300 mm edge (ratio 3.3e-6), exact in f32 and in decimal.
    e, f = (100.0, 100.0, 100.0), (400.0, 100.0, 100.0)
    faces = [
        [a, a, b],  # repeated vertex
        [a, b, (250.0, 100.0, 200.0)],  # collinear: c is the midpoint of a-b
        [(10.0, 10.0, 10.0), (20.0, 20.0, 20.0), (30.0, 30.0, 30.0)],
        [e, (250.0, 100.0 + 2.0 ** -10, 100.0), f],
        [f, (250.0, 100.0 - 2.0 ** -10, 100.0), e],
    ]
    assert c == (250.0, 100.0, 200.0)
    floor_tris = triangles_of(FLOOR)
    faces += [list(t) for t in floor_tris]
    faces += [list(reversed(t)) for t in floor_tris]
    s.add("dropped", "white", faces)
    s.skipped = {"degenerate": 3, "sliver": 2, "duplicate": 4}
    scenes.append(s)

    s = Scene("phong-extremes",
              "Cornell box with modified Phong exponents 1 (short block), 1e4 (tall block) and "
              "1e6 (back wall).",
              "The Cornell box with modified Phong blocks and back wall: Ns = 1 on the short "
              "block (Kd 0.3, Ks 0.6), 1e4 on the tall block and 1e6 on the back wall (Kd 0.1, "
              "Ks 0.85): cos^n from smooth to nearly mirror, glossy VPLs and their pdfs.",
              CORNELL_CAMERA, subdir=stiff)
    cornell_materials(s)
    s.material("light", emitter(BLACK, LIGHT_KE))
    s.material("phong1", phong((0.3, 0.3, 0.3), (0.6, 0.6, 0.6), 1.0))
    s.material("phong1e4", phong((0.1, 0.1, 0.1), (0.85, 0.85, 0.85), 1e4))
    s.material("phong1e6", phong((0.1, 0.1, 0.1), (0.85, 0.85, 0.85), 1e6))
    for obj, mat, face in [("floor", "white", FLOOR), ("ceiling", "white", CEILING),
                           ("back", "phong1e6", BACK), ("right", "green", RIGHT),
                           ("left", "red", LEFT), ("light", "light", LIGHT)]:
        s.add(obj, mat, [face])
    s.add("short_block", "phong1", BLOCKS["short_block"])
    s.add("tall_block", "phong1e4", BLOCKS["tall_block"])
    scenes.append(s)

    for name, a in [("furnace-0.999", 0.999), ("furnace-black", 0.0)]:
        scenes.append(furnace(name, a, subdir=stiff))
    return scenes


def furnace(name, a, subdir=None):
    """White furnace: the closed cube [-1, 1]^3, every face emitting Le = 1 inward with Lambert
    albedo `a`, the camera at the centre."""
    expected = 1.0 / (1.0 - a)
    s = Scene(name,
              f"White furnace: closed cube of side 2, every face Le = 1 and Lambert albedo "
              f"{a:g}; every pixel must be {expected:g}.",
              f"Closed cube (side 2, centred at the origin, camera at its centre), every face "
              f"emitting Le = 1 inward with Lambert albedo {a:g}: the radiance is "
              f"Le / (1 - a) = {expected:g} in every pixel and channel.",
              FURNACE_CAMERA, closed=True, subdir=subdir)
    s.material("furnace", emitter((a, a, a), (1.0, 1.0, 1.0)))
    for axis, label in enumerate("xyz"):
        for sign in (1.0, -1.0):
            face = cube_face(axis, sign)
            inward = tuple(-sign if i == axis else 0.0 for i in range(3))
            check_exact_normal(f"{name} face {label}", face, inward)
            s.add(f"{'p' if sign > 0 else 'n'}{label}", "furnace", [face])
    return s


def cube_face(axis, sign):
    """The face of the cube [-1, 1]^3 at coordinate `axis` = `sign`, wound inward."""
    u_axis, v_axis = [(1, 2), (2, 0), (0, 1)][axis]  # e_u x e_v = e_axis
    u = tuple(1.0 if i == u_axis else 0.0 for i in range(3))
    v = tuple(1.0 if i == v_axis else 0.0 for i in range(3))
    if sign > 0:
        u, v = v, u  # u x v = -e_axis: inward for the face at +1
    c = tuple(sign if i == axis else 0.0 for i in range(3))
    return [add(c, add(scale(u, su), scale(v, sv))) for su, sv in
            [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]]


# ---------------------------------------------------------------------------------------------
# Validation of the written text (parsed back, as the loader will see it)
# ---------------------------------------------------------------------------------------------

TOML_TOP = {"mesh", "camera", "render", "point_light"}
TOML_CAMERA = {"position", "look_at", "up", "fov", "width", "height"}
TOML_POINT = {"position", "intensity"}
OBJ_KEYS = {"mtllib", "o", "usemtl", "v", "f"}
MTL_KEYS = {"newmtl", "Kd", "Ks", "Ns", "Ni", "Ke", "illum"}


def parse_back(scene, files):
    """Parses the generated text and returns (triangles with material, materials)."""
    toml = tomllib.loads(files[f"{scene.dir}/scene.toml"])
    assert set(toml) <= TOML_TOP and {"mesh", "camera"} <= set(toml), toml.keys()
    assert set(toml["camera"]) == TOML_CAMERA
    for pl in toml.get("point_light", []):
        assert set(pl) == TOML_POINT
    assert toml["mesh"] == f"{scene.name}.obj"

    materials, current = {}, None
    for line in files[f"{scene.dir}/{scene.name}.mtl"].splitlines():
        if not line:
            continue
        key, *args = line.split()
        assert key in MTL_KEYS, line
        if key == "newmtl":
            current = args[0]
            assert current not in materials
            materials[current] = {}
        else:
            materials[current][key] = [float(a) for a in args]
    for name, m in materials.items():
        for key in ("Kd", "Ks", "Ke"):
            if key in m:
                assert len(m[key]) == 3 and min(m[key]) >= 0.0, (name, key)
        for key in ("Kd", "Ks"):
            if key in m:
                assert max(m[key]) <= 1.0, (name, key)
        illum = int(m.get("illum", [1])[0])
        if illum == 2:
            assert max(a + b for a, b in zip(m["Kd"], m["Ks"])) <= 1.0, name
        if illum == 7:
            assert "Ni" in m and max(m["Kd"]) == 0.0, name
        if illum == 3:
            assert "Ks" in m, name

    verts, tris, mat = [], [], None
    seen, skipped = set(), {"degenerate": 0, "sliver": 0, "duplicate": 0}
    lines = files[f"{scene.dir}/{scene.name}.obj"].splitlines()
    assert lines[0] == f"mtllib {scene.name}.mtl"
    for line in lines:
        if not line:
            continue
        key, *args = line.split()
        assert key in OBJ_KEYS, line
        if key == "v":
            assert len(args) == 3
            verts.append(tuple(float(a) for a in args))
        elif key == "usemtl":
            mat = args[0]
            assert mat in materials, mat
        elif key == "f":
            idx = [int(a) for a in args]
            assert len(idx) in (3, 4) and all(1 <= i <= len(verts) for i in idx), line
            for t in triangles_of([verts[i - 1] for i in idx]):
                reason = skip_reason(t, seen)
                if reason is None:
                    tris.append((mat, t))
                else:
                    skipped[reason] += 1
    assert skipped == scene.skipped, f"{scene.name}: the loader will drop {skipped}, " \
        f"expected {scene.skipped}"
    return toml, tris, materials


SLIVER_RATIO = 1e-5  # as scene::SLIVER_RATIO in the renderer


def skip_reason(t, seen):
    """Why the loader drops triangle `t` (None: it keeps it), mirroring Scene::push_triangle
    and drop_duplicate_triangles; `seen` holds the kept triangles' vertex sets."""
    twice_area = length(cross(sub(t[1], t[0]), sub(t[2], t[0])))
    if twice_area == 0.0:
        return "degenerate"
    longest2 = max(dot(e, e) for e in (sub(t[1], t[0]), sub(t[2], t[1]), sub(t[0], t[2])))
    if twice_area < SLIVER_RATIO * longest2:
        return "sliver"
    key = tuple(sorted(t))
    if key in seen:
        return "duplicate"
    seen.add(key)
    return None


def ray_triangle(o, d, t):
    """Möller-Trumbore; returns the distance or None."""
    e1, e2 = sub(t[1], t[0]), sub(t[2], t[0])
    p = cross(d, e2)
    det = dot(e1, p)
    if abs(det) < 1e-12:
        return None
    inv = 1.0 / det
    s = sub(o, t[0])
    u = dot(s, p) * inv
    if u < 0.0 or u > 1.0:
        return None
    q = cross(s, e1)
    v = dot(d, q) * inv
    if v < 0.0 or u + v > 1.0:
        return None
    dist = dot(e2, q) * inv
    return dist if dist > 1e-9 else None


def check_closed(scene, tris, origins, rays=4000):
    """Every ray from the origins hits a triangle, and hits it from the front (the side of its
    normal): the scene is closed and everything visible from inside faces inward."""
    rng = random.Random(12345)
    for o in origins:
        for _ in range(rays):
            z = 2.0 * rng.random() - 1.0
            phi = 2.0 * math.pi * rng.random()
            r = math.sqrt(max(0.0, 1.0 - z * z))
            d = (r * math.cos(phi), r * math.sin(phi), z)
            best, best_t = None, None
            for _, t in tris:
                dist = ray_triangle(o, d, t)
                if dist is not None and (best is None or dist < best):
                    best, best_t = dist, t
            assert best is not None, f"{scene.name}: ray from {o} along {d} escapes"
            assert dot(tri_normal(best_t), d) < 0.0, (
                f"{scene.name}: ray from {o} along {d} hits the back of {best_t}"
            )


def first_hit(o, d, tris):
    """(distance, material, triangle) of the nearest hit along the ray, or None."""
    best = None
    for mat, t in tris:
        dist = ray_triangle(o, d, t)
        if dist is not None and (best is None or dist < best[0]):
            best = (dist, mat, t)
    return best


def camera_frame(cam):
    """(position, forward, right, up, tan of half the vertical fov, aspect), as the renderer's
    pinhole camera: right = normalize(forward x up)."""
    pos = tuple(cam["position"])
    f = normalize(sub(tuple(cam["look_at"]), pos))
    r = normalize(cross(f, tuple(cam["up"])))
    return pos, f, r, cross(r, f), math.tan(math.radians(cam["fov"]) / 2.0), (
        cam["width"] / cam["height"])


def check_ajar_door(scene, toml, tris):
    """The camera is in the front room, sees the door but not the light; measures how much of the
    light's first bounce (the first generation of VPLs) the camera sees and how much of the view
    is lit directly."""
    geo = AJAR_GEOMETRY[1]
    pos, f, r, u, tan_half, aspect = camera_frame(toml["camera"])
    assert 0.0 < pos[0] < AJAR_W and 0.0 < pos[1] < AJAR_H and 0.0 < pos[2] < AJAR_WALL[0], pos

    def in_view(q):
        v = sub(q, pos)
        z = dot(v, f)
        return (z > 0.0 and abs(dot(v, r)) <= tan_half * aspect * z
                and abs(dot(v, u)) <= tan_half * z)

    def visible(a, b):
        """No surface strictly between the points a and b (b on a surface)."""
        dist = length(sub(b, a))
        hit = first_hit(a, normalize(sub(b, a)), tris)
        return hit is None or hit[0] > dist * (1.0 - 1e-6)

    # The door is in view and seen through the doorway; no point of the light is.
    door_centre = geo["door_centre"]
    assert in_view(door_centre)
    hit = first_hit(pos, normalize(sub(door_centre, pos)), tris)
    assert hit is not None and hit[1] == "door", hit
    (lx0, lz0), (lx1, lz1) = AJAR_LIGHT_XZ
    light_points = [(lx0 + (lx1 - lx0) * (i + 0.5) / 3.0, AJAR_LIGHT_Y,
                     lz0 + (lz1 - lz0) * (j + 0.5) / 3.0) for i in range(3) for j in range(3)]
    corners = [(x, AJAR_LIGHT_Y, z) for x in (lx0, lx1) for z in (lz0, lz1)]
    for q in light_points + corners:
        assert not visible(pos, q), f"the camera sees the light at {q}"

    rng = random.Random(2003)
    n_light, front, seen = 4000, 0, 0
    for _ in range(n_light):
        o = (lx0 + (lx1 - lx0) * rng.random(), AJAR_LIGHT_Y, lz0 + (lz1 - lz0) * rng.random())
        u1, phi = rng.random(), 2.0 * math.pi * rng.random()
        rad = math.sqrt(u1)
        d = (rad * math.cos(phi), -math.sqrt(max(0.0, 1.0 - u1)), rad * math.sin(phi))
        hit = first_hit(o, d, tris)
        assert hit is not None
        q = add(o, scale(d, hit[0]))
        front += q[2] < AJAR_WALL[0]
        seen += in_view(q) and visible(pos, q)
    n_pix, lit = 32, 0
    for j in range(n_pix):
        for i in range(n_pix):
            x = (2.0 * (i + 0.5) / n_pix - 1.0) * tan_half * aspect
            y = (1.0 - 2.0 * (j + 0.5) / n_pix) * tan_half
            d = normalize(add(f, add(scale(r, x), scale(u, y))))
            hit = first_hit(pos, d, tris)
            q = add(pos, scale(d, hit[0]))
            lit += any(visible(q, lp) for lp in light_points)
    assert seen < n_light // 20, "the camera sees too much of the light's first bounce"
    return [
        f"door {geo['angle']:g} degrees ajar, hinged at x = {geo['hinge'][0]:g}, "
        f"z = {geo['hinge'][1]:g}; gap {geo['gap_jamb']:.2f} mm at the strike jamb (narrowest), "
        f"{geo['gap_edge']:.2f} mm at the door's free edge",
        f"light's first hits (cosine rays): {front} of {n_light} land in the front room, "
        f"{seen} are visible from the camera",
        f"camera: {lit} of {n_pix * n_pix} sampled pixels see a point lit directly "
        f"(by one of 9 points on the light)",
    ]


def validate(scene, files):
    toml, tris, materials = parse_back(scene, files)
    emissive = [(m, t) for m, t in tris if max(materials[m].get("Ke", [0.0])) > 0.0]
    assert emissive or toml.get("point_light"), f"{scene.name} has no light at all"
    if scene.name == "cornell-closed-point":
        assert not emissive and len(toml["point_light"]) == 1
    if scene.closed:
        origins = [tuple(toml["camera"]["position"])]
        origins += [tuple(pl["position"]) for pl in toml.get("point_light", [])]
        if scene.name.startswith("furnace"):
            origins += [(0.5, -0.3, 0.7), (-0.9, 0.9, -0.9)]
        origins += scene.probes
        check_closed(scene, tris, origins)
    if scene.check is not None:
        scene.report = scene.check(scene, toml, tris)
    return len(tris), len(emissive)


# ---------------------------------------------------------------------------------------------
# README and main
# ---------------------------------------------------------------------------------------------


def readme(scenes, counts):
    geo = AJAR_GEOMETRY[1]
    cam = AJAR_CAMERA
    lines = [
        "# Scenes",
        "",
        "Generated by `make_scenes.py` (Python 3.11, standard library only, deterministic). To",
        "regenerate after editing the script, from the repository root:",
        "",
        "    python3 scenes/make_scenes.py          # rewrite (only files whose bytes change)",
        "    python3 scenes/make_scenes.py --check  # exit 1 if a generated file is out of date",
        "",
        "Do not edit the generated files (`scene.toml`, `.obj`, `.mtl`, this README) by hand.",
        "Other files in a scene directory (e.g. `reference.exr`) are left alone.",
        "",
        "Each `scenes/<name>/` holds `scene.toml` (camera, optional `[[point_light]]`s, the mesh),",
        "`<name>.obj` (one `o`/`usemtl` group per object; quads are split as (0,1,2), (0,2,3))",
        "and `<name>.mtl`. Units are millimetres for the Cornell scenes and `ajar-door`. The",
        "camera looks along +z with up +y, so screen right is -x: the red wall (x = 556) is on the",
        "left.",
        "",
        "| scene | triangles | emissive triangles | point lights | what it is for |",
        "| --- | ---: | ---: | ---: | --- |",
    ]
    for s in scenes:
        tris, emissive = counts[s.name]
        lines.append(f"| `{s.dir}` | {tris} | {emissive} | {len(s.point_lights)} | {s.purpose} |")
    lines += [
        "",
        "## Geometry notes",
        "",
        "- Cornell box data: Cornell University Program of Computer Graphics, in the vertex order",
        "  given there. Wall normals point into the room and the light's normal is exactly",
        "  (0, -1, 0); the script asserts both from the cross product the renderer uses,",
        "  `n = normalize((v1 - v0) x (v2 - v0))`, for both triangles of every quad.",
        "- Materials (linear RGB): white Kd (0.725, 0.71, 0.68), red (0.63, 0.065, 0.05),",
        "  green (0.14, 0.45, 0.091); light Kd 0, Ke (18.387, 13.9873, 6.75357).",
        "- The walls' front edges lie at z = 0; the front wall of the closed scenes spans",
        "  x from -1 to 557 and y from -1 to 549.8 at z = 0 (normal +z), so it overlaps every",
        "  wall edge and leaves no gap. The script checks closure by casting random rays from the",
        "  camera (and the point light) and asserting that each hits the front side of a surface.",
        "- `cornell-occluded`: the light quad is at y = 538.8, normal exactly (0, 1, 0), Kd 0:",
        "  black seen from below.",
        "- `cornell-caustic`: icospheres of subdivision level 4 (5,120 flat triangles each, no",
        "  vertex normals), radius 90 mm, centres (370, 90, 260) glass and (180, 90, 380) mirror;",
        "  the lowest vertex of each touches the floor (y = 0); every triangle is wound outward",
        "  (asserted), as the dielectric requires (outside = front of the normal).",
        "- Furnaces: cube [-1, 1]^3, one quad per face, normals inward (asserted), every face",
        "  `Kd a`, `Ke 1`; the camera at the centre, fov 90, 64 x 64.",
    ]

    def g(v):
        return "(" + ", ".join(f"{c:g}" for c in v) + ")"

    (lx0, lz0), (lx1, lz1) = AJAR_LIGHT_XZ
    x0, x1, top = AJAR_DOORWAY
    notes = []
    if "cornell-bunny" in counts:
        s, pivot, (c, sn), t = bunny_transform()
        lo, hi = BUNNY_RECORD["bbox_min"], BUNNY_RECORD["bbox_max"]
        a, b, r = BUNNY_YAW
        written = counts["cornell-bunny"][0] - counts["cornell-empty"][0]
        notes.append(
            f"`cornell-bunny`: the Stanford bunny (Stanford 3D Scanning Repository, Stanford "
            f"University Computer Graphics Laboratory; Meshlab reconstruction, read from "
            f"`../shared/data/bunny.obj` beside the repository) in the empty Cornell box. Scaled "
            f"uniformly by {BUNNY_HEIGHT:g} / {hi[1] - lo[1]:g} = {s:.6g} to {BUNNY_HEIGHT:g} mm "
            f"tall, turned by {bunny_yaw_degrees():.1f} degrees about the vertical (cos {a}/{r}, "
            f"sin {b}/{r}: x' = c x + s z, z' = -s x + c z; its nose, towards -x in the source, "
            f"points to ({-c:.2f}, 0, {sn:.2f}), towards the camera and the green wall) and moved "
            f"with the source point {g(pivot)} to {g(t)}: its lowest vertex is at y = 0 and its "
            f"footprint (bounding box in x and z) is centred at {g(BUNNY_FOOT)}. Vertices "
            f"rounded to {10.0 ** -BUNNY_DECIMALS:g} mm; "
            f"positions and faces only (no normals), in the source's order and winding; "
            f"{BUNNY_RECORD['triangles'] - written} zero-area triangles dropped. Material `bunny`, "
            f"Kd {g(BUNNY_KD)}. Without the source the script keeps (and validates) the "
            f"committed OBJ and says so.")
    furnaces = lines.index("- Furnaces: cube [-1, 1]^3, one quad per face, normals inward "
                           "(asserted), every face")
    for note in reversed(notes):
        lines[furnaces:furnaces] = textwrap.wrap(note, 92, initial_indent="- ",
                                                 subsequent_indent="  ", break_long_words=False,
                                                 break_on_hyphens=False)
    ajar_notes = [
        f"`ajar-door`: a shell x in [0, {AJAR_W:g}], y in [0, {AJAR_H:g}], z in [0, {AJAR_D:g}] "
        f"(front room z < {AJAR_WALL[0]:g}, dividing wall z in [{AJAR_WALL[0]:g}, "
        f"{AJAR_WALL[1]:g}], back room beyond), one quad per side, normals inward. The dividing "
        f"wall is a solid: three quads on each side (beside the doorway and the lintel), two "
        f"jambs and a head around the doorway x in [{x0:g}, {x1:g}], y < {top:g}. Every face "
        f"that meets another surface reaches {AJAR_LAP:g} mm into the solid behind it, so no "
        f"edge is a crack.",
        f"`ajar-door` door: a {geo['door_size'][0]:g} x {geo['door_size'][1]:g} x "
        f"{geo['door_size'][2]:g} box (6 faces, wound outward) on the back-room side, covering "
        f"the doorway with {DOOR_OVERLAP:g} mm to spare at the sides and the top, hinged about the "
        f"vertical line x = {geo['hinge'][0]:g}, z = {geo['hinge'][1]:g} ({DOOR_EMBED:g} mm "
        f"inside the wall; its bottom is {DOOR_EMBED:g} mm inside the floor) and swung "
        f"{geo['angle']:g} degrees into the back room. Its wall side leaves the wall at "
        f"x = {geo['seal_x']:.1f}, so the wedge between door and wall is closed at the hinge and "
        f"open at the free edge ({geo['gap_edge']:.1f} mm from the wall) and along the top; its "
        f"narrowest part, at the strike-side jamb, is {geo['gap_jamb']:.2f} mm. (A "
        f"{DOOR_THICKNESS:g} mm door inside the {x1 - x0:g} mm doorway would not do: it clears "
        f"the {AJAR_WALL[1] - AJAR_WALL[0]:g} mm frame only beyond "
        f"{math.degrees(math.atan2(DOOR_THICKNESS, x1 - x0)):.1f} degrees.)",
        f"`ajar-door` light: {lx1 - lx0:g} x {lz1 - lz0:g} at y = {AJAR_LIGHT_Y:g}, normal "
        f"exactly (0, -1, 0), Kd 0, Ke {g(AJAR_LIGHT_KE)}; walls and ceiling Kd 0.7, floor "
        f"(0.6, 0.5, 0.4), door (0.5, 0.3, 0.2). Camera at {g(cam['position'])} looking at "
        f"{g(cam['look_at'])}, fov {cam['fov']:g}: it sees the door through the doorway but "
        f"not the light (asserted). The closure check also casts rays from both rooms, the "
        f"doorway, the wedge between door and wall and from just below the light.",
    ]
    for note in ajar_notes:
        lines += textwrap.wrap(note, 92, initial_indent="- ", subsequent_indent="  ",
                               break_long_words=False, break_on_hyphens=False)
    lines += [
        "",
        "Findings about the given data (printed by the script as well):",
        "",
    ]
    lines += [f"- {f}" for f in FINDINGS]
    return "\n".join(lines) + "\n"


def main():
    check = "--check" in sys.argv[1:]
    scenes = make_scenes()
    outputs, counts = {}, {}
    for s in scenes:
        files = s.files()
        counts[s.name] = validate(s, files)
        outputs.update(files)
    outputs["README.md"] = readme(scenes, counts)

    stale = []
    for rel, text in outputs.items():
        path = HERE / rel
        data = text.encode("utf-8")
        if path.exists() and path.read_bytes() == data:
            continue
        stale.append(rel)
        if not check:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(data)

    for s in scenes:
        tris, emissive = counts[s.name]
        print(f"{s.name:22s} {tris:6d} triangles, {emissive:3d} emissive, "
              f"{len(s.point_lights)} point light(s)")
    for f in FINDINGS + NOTES:
        print(f"note: {f}")
    for s in scenes:
        for line in s.report:
            print(f"{s.name}: {line}")
    if check:
        if stale:
            print("out of date: " + ", ".join(stale))
            return 1
        print("all generated files are up to date")
    else:
        print(f"wrote {len(stale)} file(s), {len(outputs) - len(stale)} unchanged")
    return 0


if __name__ == "__main__":
    sys.exit(main())
