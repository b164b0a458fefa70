#!/usr/bin/env python3
"""Convert a wisp scene directory (scene.toml + OBJ/MTL) into a Mitsuba 3 scene dict.

The conversion is the one that agrees with wisp's references (shared NOTES, "Peers on this
machine"):

- `perspective` sensor, `to_world` = look_at(position, look_at, up), `fov` = the scene's vertical
  fov with `fov_axis` "y"; `hdrfilm` (the scene's width/height, `box` filter, rgb float32);
  `independent` sampler; `path` integrator with `max_depth` -1. Image left is +x as in wisp.
- One PLY mesh per material, vertices as in the OBJ, flat shading (`face_normals`); polygons are
  triangulated as a fan (0, i, i+1), as tobj does.
- Lambert (MTL illum 0-2 with Ks = 0): a `twosided` `diffuse` with Kd.
- Emitters (Ke > 0): a one-sided `area` emitter (radiance Ke) on a plain, one-sided `diffuse`
  with their Kd; they emit on the side of the winding normal (counter-clockwise front).
- Mirrors (illum 3, 5): a `twosided` `conductor` with `material` "none" and reflectance Ks.
- Dielectrics (illum 4, 6, 7): a `dielectric` with `int_ior` Ni, `ext_ior` 1.
- Modified Phong (illum 2 with Ks > 0): NOT exact. Mitsuba has no modified Phong. With
  `phong="approx"` it becomes a `blendbsdf` of a `diffuse` and a Beckmann `roughconductor`
  (perfect-conductor Fresnel) whose lobe width matches cos^n around the mirror direction,
  alpha = sqrt(2 / (4 n + 2)); a warning is recorded. With `phong="refuse"` it raises.
- `[[point_light]]` -> a `point` emitter with `intensity` (W/sr).
- `[[procedural]]` shapes are not supported (raises).

Usage as a script (a check of the conversion, needs mitsuba):
    python3 mitsuba_scene.py SCENE_DIR [--render SPP OUT.exr] [--variant V]
"""

from __future__ import annotations

import math
import os
import struct
import sys
import tempfile
import tomllib
from dataclasses import dataclass, field
from pathlib import Path


class SceneError(Exception):
    """The scene cannot be converted (or not exactly, where exactness was asked for)."""


@dataclass
class MtlMaterial:
    name: str
    kd: tuple = (0.0, 0.0, 0.0)
    ks: tuple = (0.0, 0.0, 0.0)
    ke: tuple = (0.0, 0.0, 0.0)
    ns: float | None = None
    ni: float | None = None
    illum: int | None = None


# wisp's loader gives faces without a (known) material a Lambert Kd 0.5.
DEFAULT_MATERIAL = MtlMaterial(name="default", kd=(0.5, 0.5, 0.5), illum=1)


@dataclass
class ObjMesh:
    """Triangles grouped by material name (None: no usemtl / default material)."""

    positions: list = field(default_factory=list)  # [(x, y, z)]
    groups: dict = field(default_factory=dict)  # material name -> [(i0, i1, i2)] (0-based)
    mtllibs: list = field(default_factory=list)


def _floats(parts, n, where):
    if len(parts) < n:
        raise SceneError(f"{where}: expected {n} numbers, got {len(parts)}")
    try:
        vals = tuple(float(p) for p in parts[:n])
    except ValueError as e:
        raise SceneError(f"{where}: {e}") from None
    if not all(math.isfinite(v) for v in vals):
        raise SceneError(f"{where}: non-finite number")
    return vals


def _logical_lines(text):
    """Lines with comments stripped and backslash continuations joined, with 1-based numbers."""
    pending, start = "", None
    for no, raw in enumerate(text.splitlines(), 1):
        line = raw.split("#", 1)[0].rstrip()
        if start is None:
            start = no
        if line.endswith("\\"):
            pending += line[:-1] + " "
            continue
        yield start, pending + line
        pending, start = "", None
    if pending:
        yield start, pending


def parse_obj(path: Path) -> ObjMesh:
    """Parse `v`, `f`, `usemtl`, `mtllib` (tobj-like): `f` corners may be `v`, `v/vt`, `v//vn`,
    `v/vt/vn`; negative indices count back from the last vertex read so far; polygons are
    triangulated as a fan."""
    mesh = ObjMesh()
    current = None
    text = path.read_text()
    for no, line in _logical_lines(text):
        parts = line.split()
        if not parts:
            continue
        key, args = parts[0], parts[1:]
        where = f"{path}:{no}"
        if key == "v":
            mesh.positions.append(_floats(args, 3, where))
        elif key == "f":
            if len(args) < 3:
                raise SceneError(f"{where}: a face needs at least 3 corners")
            idx = []
            for corner in args:
                first = corner.split("/", 1)[0]
                try:
                    i = int(first)
                except ValueError:
                    raise SceneError(f"{where}: bad face index '{corner}'") from None
                n = len(mesh.positions)
                if i > 0:
                    j = i - 1
                elif i < 0:
                    j = n + i
                else:
                    raise SceneError(f"{where}: face index 0")
                if not 0 <= j < n:
                    raise SceneError(f"{where}: face index {i} out of range ({n} vertices)")
                idx.append(j)
            tris = mesh.groups.setdefault(current, [])
            for k in range(1, len(idx) - 1):
                tris.append((idx[0], idx[k], idx[k + 1]))
        elif key == "usemtl":
            current = " ".join(args) if args else None
        elif key == "mtllib":
            mesh.mtllibs.extend(args)
        # vt, vn, o, g, s, l, p, ...: not needed for the geometry.
    return mesh


def parse_mtl(path: Path) -> dict:
    mats: dict = {}
    cur = None
    for no, line in _logical_lines(path.read_text()):
        parts = line.split()
        if not parts:
            continue
        key, args = parts[0], parts[1:]
        where = f"{path}:{no}"
        if key == "newmtl":
            if not args:
                raise SceneError(f"{where}: newmtl without a name")
            cur = MtlMaterial(name=" ".join(args))
            mats[cur.name] = cur
            continue
        if cur is None:
            continue
        if key in ("Kd", "Ks", "Ke"):
            vals = _floats(args, 1, where)
            vals = _floats(args, 3, where) if len(args) >= 3 else (vals[0],) * 3
            setattr(cur, key.lower(), vals)
        elif key == "Ns":
            cur.ns = _floats(args, 1, where)[0]
        elif key == "Ni":
            cur.ni = _floats(args, 1, where)[0]
        elif key == "illum":
            try:
                cur.illum = int(args[0])
            except (IndexError, ValueError):
                raise SceneError(f"{where}: bad illum") from None
        # Ka, d, Tf and the rest: not used by wisp's materials.
    return mats


def _write_ply(path: Path, positions, tris):
    """Binary little-endian PLY with only the vertices the triangles use."""
    remap: dict = {}
    verts = []
    faces = []
    for tri in tris:
        out = []
        for i in tri:
            if i not in remap:
                remap[i] = len(verts)
                verts.append(positions[i])
            out.append(remap[i])
        faces.append(out)
    header = (
        "ply\nformat binary_little_endian 1.0\n"
        f"element vertex {len(verts)}\nproperty float x\nproperty float y\nproperty float z\n"
        f"element face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n"
    )
    with open(path, "wb") as f:
        f.write(header.encode("ascii"))
        f.write(b"".join(struct.pack("<3f", *v) for v in verts))
        f.write(b"".join(struct.pack("<B3i", 3, *t) for t in faces))


def _clean_triangles(positions, tris):
    """Drop zero-area triangles and repeated triangles (same corners, either winding; the first
    is kept), as wisp's loader does. Returns (kept, dropped_count)."""
    kept, seen, dropped = [], set(), 0
    for t in tris:
        a, b, c = (positions[i] for i in t)
        e1 = [b[k] - a[k] for k in range(3)]
        e2 = [c[k] - a[k] for k in range(3)]
        cr = (
            e1[1] * e2[2] - e1[2] * e2[1],
            e1[2] * e2[0] - e1[0] * e2[2],
            e1[0] * e2[1] - e1[1] * e2[0],
        )
        if cr == (0.0, 0.0, 0.0):
            dropped += 1
            continue
        key = tuple(sorted((a, b, c)))
        if key in seen:
            dropped += 1
            continue
        seen.add(key)
        kept.append(t)
    return kept, dropped


def _rgb(v):
    return {"type": "rgb", "value": [float(x) for x in v]}


def _bsdf_for(m: MtlMaterial, phong: str, warnings: list):
    """Mitsuba BSDF dict for an MTL material (without emission), and whether it is exact."""
    ks_max = max(m.ks)
    illum = m.illum if m.illum is not None else (2 if ks_max > 0 else 1)
    if illum in (3, 5):
        return {
            "type": "twosided",
            "bsdf": {"type": "conductor", "material": "none", "specular_reflectance": _rgb(m.ks)},
        }, True
    if illum in (4, 6, 7):
        if m.ni is None:
            raise SceneError(f"material '{m.name}': a dielectric (illum {illum}) needs Ni")
        return {"type": "dielectric", "int_ior": float(m.ni), "ext_ior": 1.0}, True
    if illum == 2 and ks_max > 0:
        n = m.ns if m.ns is not None else 1.0
        msg = (
            f"material '{m.name}' is modified Phong (Kd {m.kd}, Ks {m.ks}, Ns {n}): Mitsuba has "
            "no exact equivalent"
        )
        if phong == "refuse":
            raise SceneError(msg + " (refused: --phong refuse)")
        alpha = min(max(math.sqrt(2.0 / (4.0 * n + 2.0)), 1e-3), 1.0)
        skd, sks = sum(m.kd), sum(m.ks)
        w = sks / (skd + sks)
        warnings.append(
            msg + f"; approximated by blendbsdf(diffuse, Beckmann roughconductor alpha "
            f"{alpha:.4g}, weight {w:.3g}): means will not match the reference exactly"
        )
        diffuse = {"type": "diffuse", "reflectance": _rgb([k / (1.0 - w) for k in m.kd])}
        glossy = {
            "type": "roughconductor",
            "material": "none",
            "distribution": "beckmann",
            "alpha": alpha,
            "specular_reflectance": _rgb([k / w for k in m.ks]),
        }
        return {
            "type": "twosided",
            "bsdf": {"type": "blendbsdf", "weight": w, "bsdf_0": diffuse, "bsdf_1": glossy},
        }, False
    if illum not in (0, 1, 2):
        raise SceneError(f"material '{m.name}': illum {illum} is not supported")
    return {"type": "twosided", "bsdf": {"type": "diffuse", "reflectance": _rgb(m.kd)}}, True


@dataclass
class Converted:
    scene: dict
    width: int
    height: int
    exact: bool
    warnings: list
    triangles: int
    name: str


def convert(scene_dir, mesh_dir, phong: str = "approx") -> Converted:
    """Convert `scene_dir` (a directory with scene.toml, or the scene.toml itself) into a Mitsuba
    scene dict; PLY files are written into `mesh_dir`, which must live until `mi.load_dict`."""
    scene_dir = Path(scene_dir)
    toml_path = scene_dir if scene_dir.is_file() else scene_dir / "scene.toml"
    with open(toml_path, "rb") as f:
        cfg = tomllib.load(f)
    if cfg.get("procedural"):
        raise SceneError(f"{toml_path}: [[procedural]] shapes are not supported by this converter")
    cam = cfg["camera"]
    width, height = int(cam["width"]), int(cam["height"])
    obj_path = toml_path.parent / cfg["mesh"]
    mesh = parse_obj(obj_path)
    materials: dict = {}
    for lib in mesh.mtllibs:
        materials.update(parse_mtl(obj_path.parent / lib))

    warnings: list = []
    exact = True
    scene = {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": -1},
        "sensor": {
            "type": "perspective",
            "fov": float(cam["fov"]),
            "fov_axis": "y",
            "to_world": {
                "__look_at__": (
                    [float(x) for x in cam["position"]],
                    [float(x) for x in cam["look_at"]],
                    [float(x) for x in cam["up"]],
                )
            },
            "sampler": {"type": "independent", "sample_count": 1},
            "film": {
                "type": "hdrfilm",
                "width": width,
                "height": height,
                "pixel_format": "rgb",
                "component_format": "float32",
                "rfilter": {"type": "box"},
            },
        },
    }
    mesh_dir = Path(mesh_dir)
    n_tris = 0
    for k, (mat_name, tris) in enumerate(mesh.groups.items()):
        mat = materials.get(mat_name)
        if mat is None:
            if mat_name is not None:
                warnings.append(f"usemtl '{mat_name}' is not in the MTL: default Lambert 0.5")
            mat = DEFAULT_MATERIAL
        tris, dropped = _clean_triangles(mesh.positions, tris)
        if dropped:
            warnings.append(f"material '{mat.name}': dropped {dropped} degenerate/duplicate triangles")
        if not tris:
            continue
        n_tris += len(tris)
        ply = mesh_dir / f"mesh{k:03d}.ply"
        _write_ply(ply, mesh.positions, tris)
        emits = max(mat.ke) > 0
        illum = mat.illum if mat.illum is not None else (2 if max(mat.ks) > 0 else 1)
        if emits and illum in (0, 1, 2) and not (illum == 2 and max(mat.ks) > 0):
            bsdf, ok = {"type": "diffuse", "reflectance": _rgb(mat.kd)}, True
        else:
            bsdf, ok = _bsdf_for(mat, phong, warnings)
        exact &= ok
        shape = {"type": "ply", "filename": str(ply), "face_normals": True, "bsdf": bsdf}
        if emits:
            shape["emitter"] = {"type": "area", "radiance": _rgb(mat.ke)}
        key = "".join(c if c.isalnum() else "_" for c in str(mat.name))
        scene[f"shape_{k:03d}_{key}"] = shape
    for i, light in enumerate(cfg.get("point_light", [])):
        scene[f"point_light_{i}"] = {
            "type": "point",
            "position": [float(x) for x in light["position"]],
            "intensity": _rgb(light["intensity"]),
        }
    return Converted(scene, width, height, exact, warnings, n_tris, toml_path.parent.name)


def resolve_transforms(d, mi):
    """Replace the `__look_at__` placeholders by Mitsuba transforms (needs a variant set)."""
    if isinstance(d, dict):
        if "__look_at__" in d and len(d) == 1:
            o, t, u = d["__look_at__"]
            return mi.ScalarTransform4f().look_at(origin=o, target=t, up=u)
        return {k: resolve_transforms(v, mi) for k, v in d.items()}
    return d


def load(scene_dir, mi, phong: str = "approx"):
    """Convert and load a wisp scene with Mitsuba (a variant must be set). Returns
    (mitsuba scene, Converted)."""
    with tempfile.TemporaryDirectory(prefix="wisp-peer-mesh-") as tmp:
        conv = convert(scene_dir, tmp, phong)
        scene = mi.load_dict(resolve_transforms(conv.scene, mi))
    return scene, conv


def main(argv):
    import argparse

    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("scene")
    p.add_argument("--render", nargs=2, metavar=("SPP", "OUT"))
    p.add_argument("--variant", default=os.environ.get("WISP_PEER_VARIANT", "llvm_ad_rgb"))
    p.add_argument("--phong", choices=["approx", "refuse"], default="approx")
    a = p.parse_args(argv)
    if not a.render:
        import json

        with tempfile.TemporaryDirectory() as tmp:
            conv = convert(a.scene, tmp, a.phong)
        print(json.dumps(conv.scene, indent=1, default=str))
        for w in conv.warnings:
            print("warning:", w, file=sys.stderr)
        return 0
    import mitsuba as mi

    mi.set_variant(a.variant)
    scene, conv = load(a.scene, mi, a.phong)
    for w in conv.warnings:
        print("warning:", w, file=sys.stderr)
    img = mi.render(scene, spp=int(a.render[0]))
    mi.Bitmap(img).write(a.render[1])
    print("wrote", a.render[1])
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
