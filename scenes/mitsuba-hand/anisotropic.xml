<?xml version="1.0" encoding="utf-8"?>
<!-- Anisotropic rough conductors (alpha_u != alpha_v) on rectangles whose uv axes are turned
     in their planes, under a rectangle area light, written by hand to check against Mitsuba 3
     that wisp orients the roughness along the surface's dp_du (scripts/mitsuba-check.py). -->
<scene version="3.0.0">
    <default name="spp" value="64"/>

    <integrator type="path">
        <integer name="max_depth" value="-1"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="45"/>
        <transform name="to_world">
            <lookat origin="0, 1.6, 3.2" target="0, 0.2, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent">
            <integer name="sample_count" value="$spp"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="160"/>
            <integer name="height" value="120"/>
            <string name="pixel_format" value="rgb"/>
            <rfilter type="box"/>
        </film>
    </sensor>

    <!-- The floor: GGX, rough across u (the world x axis turned by 30 degrees). -->
    <shape type="rectangle">
        <transform name="to_world">
            <rotate z="1" angle="30"/>
            <rotate x="1" angle="-90"/>
            <scale value="2"/>
        </transform>
        <bsdf type="roughconductor">
            <string name="distribution" value="ggx"/>
            <float name="alpha_u" value="0.04"/>
            <float name="alpha_v" value="0.4"/>
            <string name="material" value="Au"/>
        </bsdf>
    </shape>

    <!-- A panel facing the camera: Beckmann, rough along v, turned by -50 degrees. -->
    <shape type="rectangle">
        <transform name="to_world">
            <rotate z="1" angle="-50"/>
            <scale value="0.5"/>
            <rotate x="1" angle="-20"/>
            <translate value="0.6, 0.6, -0.6"/>
        </transform>
        <bsdf type="roughconductor">
            <float name="alpha_u" value="0.3"/>
            <float name="alpha_v" value="0.05"/>
            <string name="material" value="Cu"/>
        </bsdf>
    </shape>

    <shape type="rectangle">
        <transform name="to_world">
            <rotate x="1" angle="90"/>
            <scale value="0.25, 0.6, 1"/>
            <translate value="0, 2.2, -1.2"/>
        </transform>
        <emitter type="area">
            <rgb name="radiance" value="20, 20, 20"/>
        </emitter>
    </shape>
</scene>
