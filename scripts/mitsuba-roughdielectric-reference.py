#!/usr/bin/env python3
"""Prints the ROUGH_DIELECTRIC rows of src/material/mitsuba_reference.rs: Mitsuba 3's
`roughdielectric` evaluated in the local frame (z = normal), radiance mode.

Run with the venv that holds Mitsuba 3.9.1 (`pip install mitsuba==3.9.1`):

    ~/.cache/wisp-peer/venv/bin/python scripts/mitsuba-roughdielectric-reference.py

Mitsuba's `si.wi` is wisp's `wo` (towards the eye), Mitsuba's `wo` is wisp's `wi`; `eval`
includes the cosine of Mitsuba's `wo`, so each row holds `f cos θi` in wisp's terms.
"""

import math

import mitsuba as mi

mi.set_variant("scalar_rgb")

KS = [0.9, 0.6, 0.3]
KT = [0.2, 0.5, 0.8]


def direction(theta_deg, phi_deg, below=False):
    t, p = math.radians(theta_deg), math.radians(phi_deg)
    z = math.cos(t)
    return [math.sin(t) * math.cos(p), math.sin(t) * math.sin(p), -z if below else z]


def refracted(wo, eta):
    """The specular refraction of wo (eta = inside over outside; wo on either side)."""
    cos_o = wo[2]
    rel = eta if cos_o > 0 else 1 / eta
    sin2_t = (1 - cos_o * cos_o) / (rel * rel)
    scale = 1 / rel
    if sin2_t > 0.9:
        # Total internal reflection of the specular ray: a direction transmitted at about
        # 72 degrees, which rough microfacets still reach.
        scale *= math.sqrt(0.9 / sin2_t)
        sin2_t = 0.9
    cos_t = math.sqrt(1 - sin2_t)
    # Tangential part reversed and scaled, normal part on the other side.
    return [-wo[0] * scale, -wo[1] * scale, -math.copysign(cos_t, cos_o)]


def perturbed(w, dtheta_deg, dphi_deg):
    theta = math.degrees(math.acos(max(-1.0, min(1.0, abs(w[2])))))
    phi = math.degrees(math.atan2(w[1], w[0]))
    return direction(theta + dtheta_deg, phi + dphi_deg, below=w[2] < 0)


# (distribution, alpha, int_ior, ext_ior, wo, wi)
CASES = []
for distr, alpha, int_ior, ext_ior in [
    ("beckmann", 0.1, 1.5, 1.0),
    ("ggx", 0.3, 1.5, 1.0),
    ("ggx", 0.5, 1.33, 1.0),
    ("beckmann", 0.3, 1.0, 1.5),
]:
    eta = int_ior / ext_ior
    for wo in [direction(0, 0), direction(35, 20), direction(65, 200)]:
        # Reflected near the mirror direction, and transmitted near the refracted one.
        mirror = [-wo[0], -wo[1], wo[2]]
        CASES.append((distr, alpha, int_ior, ext_ior, wo, perturbed(mirror, 4, 10)))
        CASES.append((distr, alpha, int_ior, ext_ior, wo, perturbed(refracted(wo, eta), 3, -8)))
    # Seen from inside: transmitted out (within the critical angle for eta > 1), reflected
    # inside, and beyond the critical angle (total internal reflection of the specular ray).
    for theta in [20, 55]:
        wo = direction(theta, 120, below=True)
        mirror = [-wo[0], -wo[1], wo[2]]
        CASES.append((distr, alpha, int_ior, ext_ior, wo, perturbed(mirror, -3, 6)))
        CASES.append((distr, alpha, int_ior, ext_ior, wo, direction(30, 300)))

print("pub const ROUGH_DIELECTRIC: &[(MicrofacetKind, f32, f32, f32, [f32; 3], [f32; 3], [f32; 3], f32)] = &[")
for distr, alpha, int_ior, ext_ior, wo, wi in CASES:
    bsdf = mi.load_dict(
        {
            "type": "roughdielectric",
            "distribution": distr,
            "alpha": alpha,
            "int_ior": int_ior,
            "ext_ior": ext_ior,
            "specular_reflectance": {"type": "rgb", "value": KS},
            "specular_transmittance": {"type": "rgb", "value": KT},
        }
    )
    ctx = mi.BSDFContext()
    si = mi.SurfaceInteraction3f()
    si.n = mi.Normal3f(0, 0, 1)
    si.sh_frame = mi.Frame3f(mi.Vector3f(0, 0, 1))
    si.wi = mi.Vector3f(wo)
    f = bsdf.eval(ctx, si, mi.Vector3f(wi))
    pdf = bsdf.pdf(ctx, si, mi.Vector3f(wi))
    kind = "Beckmann" if distr == "beckmann" else "Ggx"
    vec = lambda v: "[" + ", ".join(f"{x:.9e}" for x in v) + "]"
    print("    (")
    print(f"        MicrofacetKind::{kind},")
    print(f"        {alpha},")
    print(f"        {int_ior},")
    print(f"        {ext_ior},")
    print(f"        {vec(wo)},")
    print(f"        {vec(wi)},")
    print(f"        {vec([f[0], f[1], f[2]])},")
    print(f"        {pdf:.9e},")
    print("    ),")
print("];")
