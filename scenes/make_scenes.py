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


class Scene:
    def __init__(self, name, comment, purpose, camera, closed=False):
        self.name = name
        self.comment = comment  # one line, top of scene.toml
        self.purpose = purpose  # for the README
        self.camera = camera
        self.closed = closed
        self.point_lights = []  # (position, intensity)
        self.materials = {}  # name -> [(key, value)], in insertion order
        self.objects = []  # (object name, material name, faces); a face is a list of points
        self.meshes = []  # (object name, material name, points, index triples)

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
        for pos, intensity in self.point_lights:
            lines += ["", "[[point_light]]", f"position = {toml_vec(pos)}",
                      f"intensity = {toml_vec(intensity)}"]
        return "\n".join(lines) + "\n"

    def obj(self):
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
        for obj, mat, *_ in self.objects + self.meshes:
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
            f"{self.name}/scene.toml": self.scene_toml(),
            f"{self.name}/{self.name}.obj": self.obj(),
            f"{self.name}/{self.name}.mtl": self.mtl(),
        }


# ---------------------------------------------------------------------------------------------
# The scenes
# ---------------------------------------------------------------------------------------------

BLOCKS = verify_cornell_data()


def cornell_base(scene, blocks=True, light=LIGHT, front=False, area_light=True, glossy=None):
    """Walls (+ light, blocks, front wall) of the Cornell box. `glossy`: material name used for
    the back wall and the blocks."""
    scene.material("white", lambert(WHITE))
    scene.material("red", lambert(RED))
    scene.material("green", lambert(GREEN))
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

    s = Scene("cornell-occluded",
              "Cornell box whose one-sided light hangs 10 mm below the ceiling facing up: lit "
              "only via the ceiling.",
              "The Cornell box with the light 10 mm below the ceiling, facing up (black "
              "underneath): the room is lit only by light escaping the 10 mm gap after bouncing "
              "off the ceiling. No point below the light receives direct light (it sees the light's "
              "black back); only the ceiling above it does.",
              CORNELL_CAMERA)
    cornell_base(s, light=LIGHT_UP)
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
              "converge to `pt` here (DESIGN.md 6.2a).",
              CLOSED_CAMERA, closed=True)
    cornell_base(s, blocks=False, front=True, area_light=False)
    s.point_lights.append(((278.0, 274.4, 279.6), (100000.0, 100000.0, 100000.0)))
    scenes.append(s)

    for name, a in [("furnace", 0.5), ("furnace-0.9", 0.9)]:
        expected = 1.0 / (1.0 - a)
        s = Scene(name,
                  f"White furnace: closed cube of side 2, every face Le = 1 and Lambert albedo "
                  f"{a:g}; every pixel must be {expected:g}.",
                  f"Closed cube (side 2, centred at the origin, camera at its centre), every face "
                  f"emitting Le = 1 inward with Lambert albedo {a:g}: the radiance is "
                  f"Le / (1 - a) = {expected:g} in every pixel and channel.",
                  FURNACE_CAMERA, closed=True)
        s.material("furnace", emitter((a, a, a), (1.0, 1.0, 1.0)))
        for axis, label in enumerate("xyz"):
            for sign in (1.0, -1.0):
                face = cube_face(axis, sign)
                inward = tuple(-sign if i == axis else 0.0 for i in range(3))
                check_exact_normal(f"{name} face {label}", face, inward)
                s.add(f"{'p' if sign > 0 else 'n'}{label}", "furnace", [face])
        scenes.append(s)
    return scenes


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

TOML_TOP = {"mesh", "camera", "point_light"}
TOML_CAMERA = {"position", "look_at", "up", "fov", "width", "height"}
TOML_POINT = {"position", "intensity"}
OBJ_KEYS = {"mtllib", "o", "usemtl", "v", "f"}
MTL_KEYS = {"newmtl", "Kd", "Ks", "Ns", "Ni", "Ke", "illum"}


def parse_back(scene, files):
    """Parses the generated text and returns (triangles with material, materials)."""
    toml = tomllib.loads(files[f"{scene.name}/scene.toml"])
    assert set(toml) <= TOML_TOP and {"mesh", "camera"} <= set(toml), toml.keys()
    assert set(toml["camera"]) == TOML_CAMERA
    for pl in toml.get("point_light", []):
        assert set(pl) == TOML_POINT
    assert toml["mesh"] == f"{scene.name}.obj"

    materials, current = {}, None
    for line in files[f"{scene.name}/{scene.name}.mtl"].splitlines():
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
    lines = files[f"{scene.name}/{scene.name}.obj"].splitlines()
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
                area = 0.5 * length(cross(sub(t[1], t[0]), sub(t[2], t[0])))
                assert area > 0.0, f"degenerate triangle in {scene.name}: {t}"
                tris.append((mat, t))
    return toml, tris, materials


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
        check_closed(scene, tris, origins)
    return len(tris), len(emissive)


# ---------------------------------------------------------------------------------------------
# README and main
# ---------------------------------------------------------------------------------------------


def readme(scenes, counts):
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
        "and `<name>.mtl`. Units are millimetres for the Cornell scenes. The camera looks along",
        "+z with up +y, so screen right is -x: the red wall (x = 556) is on the left.",
        "",
        "| scene | triangles | emissive triangles | point lights | what it is for |",
        "| --- | ---: | ---: | ---: | --- |",
    ]
    for s in scenes:
        tris, emissive = counts[s.name]
        lines.append(f"| `{s.name}` | {tris} | {emissive} | {len(s.point_lights)} | {s.purpose} |")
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
    for f in FINDINGS:
        print(f"note: {f}")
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
