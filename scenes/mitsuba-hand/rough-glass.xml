<?xml version="1.0" encoding="utf-8"?>
<!-- A rough glass block (GGX, alpha 0.2, bk7 in air), a rough water slab (Beckmann, alpha
     0.3) and a single rough pane over a diffuse floor under a rectangle area light, written
     by hand to check wisp's roughdielectric against Mitsuba 3 (scripts/mitsuba-check.py).
     8 runs of 64 spp per side: wisp / Mitsuba - 1 = +0.86 +- 0.20 % (R), +0.78 +- 0.22 % (G),
     +0.63 +- 0.26 % (B); the same file with a diffuse 0.5 in place of each roughdielectric
     differs alike, +0.84 +- 0.04 %, +0.74 +- 0.04 %, +0.59 +- 0.04 %, so the offset is not the
     glass's (it grows with the floor's albedo; not explained yet), and what the glass adds
     agrees within noise (+0.02 +- 0.21 %, +0.04 +- 0.23 %, +0.04 +- 0.26 %). -->
<scene version="3.0.0">
    <default name="spp" value="64"/>

    <integrator type="path">
        <integer name="max_depth" value="-1"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="45"/>
        <transform name="to_world">
            <lookat origin="0, 1.4, 3.4" target="0, 0.45, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent">
            <integer name="sample_count" value="$spp"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="96"/>
            <integer name="height" value="72"/>
            <string name="pixel_format" value="rgb"/>
            <rfilter type="box"/>
        </film>
    </sensor>

    <bsdf type="twosided" id="floor">
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.7, 0.6, 0.45"/>
        </bsdf>
    </bsdf>

    <shape type="rectangle">
        <transform name="to_world">
            <rotate x="1" angle="-90"/>
            <scale value="3"/>
        </transform>
        <ref id="floor"/>
    </shape>

    <!-- Flat shapes only, which both renderers intersect alike (wisp tessellates a sphere),
         none touching the floor. A closed glass block: light enters and leaves it. -->
    <shape type="cube">
        <transform name="to_world">
            <scale value="0.3"/>
            <rotate y="1" angle="25"/>
            <rotate x="1" angle="10"/>
            <translate value="-0.55, 0.4, 0"/>
        </transform>
        <bsdf type="roughdielectric">
            <string name="distribution" value="ggx"/>
            <float name="alpha" value="0.2"/>
            <string name="int_ior" value="bk7"/>
            <string name="ext_ior" value="air"/>
        </bsdf>
    </shape>

    <!-- A slab of water, lifted off the floor. -->
    <shape type="cube">
        <transform name="to_world">
            <scale value="0.3, 0.12, 0.3"/>
            <rotate y="1" angle="30"/>
            <translate value="0.6, 0.2, 0.2"/>
        </transform>
        <bsdf type="roughdielectric">
            <float name="alpha" value="0.3"/>
            <string name="int_ior" value="water"/>
            <rgb name="specular_transmittance" value="0.9, 0.95, 1.0"/>
        </bsdf>
    </shape>

    <!-- One rough interface, no volume behind it: the camera sees the floor through its
         "inside", so the 1 / eta^2 of radiance mode is not undone by a second crossing. -->
    <shape type="rectangle">
        <transform name="to_world">
            <scale value="0.35, 0.25, 1"/>
            <translate value="0.1, 0.55, 1.2"/>
        </transform>
        <bsdf type="roughdielectric">
            <string name="distribution" value="ggx"/>
            <float name="alpha" value="0.15"/>
            <float name="int_ior" value="1.5"/>
            <float name="ext_ior" value="1"/>
        </bsdf>
    </shape>

    <shape type="rectangle">
        <transform name="to_world">
            <rotate x="1" angle="90"/>
            <scale value="0.6"/>
            <translate value="0.2, 2.4, 0.6"/>
        </transform>
        <emitter type="area">
            <rgb name="radiance" value="12, 12, 12"/>
        </emitter>
    </shape>
</scene>
