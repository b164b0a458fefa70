<?xml version="1.0" encoding="utf-8"?>
<!-- A box of five walls (rectangles), a rectangle area light, a sphere and a PLY block, written
     by hand (not by wisp export) to check wisp's Mitsuba reader against Mitsuba 3 itself:
     scripts/mitsuba-check.sh, docs/mitsuba-check.md. Metres; open at +z. -->
<scene version="3.0.0">
    <default name="spp" value="64"/>
    <default name="block_angle" value="-25"/>

    <integrator type="path">
        <integer name="max_depth" value="-1"/>
    </integrator>

    <!-- fov along x (Mitsuba's default axis) of a 4:3 film: wisp converts it to vertical. -->
    <sensor type="perspective">
        <float name="fov" value="52"/>
        <transform name="to_world">
            <lookat origin="0, 1, 3.6" target="0, 0.95, 0" up="0, 1, 0"/>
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

    <bsdf type="twosided" id="white">
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.75, 0.74, 0.70"/>
        </bsdf>
    </bsdf>
    <bsdf type="twosided" id="red">
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.63, 0.07, 0.05"/>
        </bsdf>
    </bsdf>
    <bsdf type="twosided" id="green">
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.12, 0.45, 0.10"/>
        </bsdf>
    </bsdf>

    <!-- Walls: the unit rectangle [-1, 1]^2 (normal +z) turned to face the inside. -->
    <shape type="rectangle" id="floor">
        <transform name="to_world">
            <rotate x="1" angle="-90"/>
        </transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle" id="ceiling">
        <transform name="to_world">
            <rotate x="1" angle="90"/>
            <translate y="2"/>
        </transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle" id="back">
        <transform name="to_world">
            <translate x="0" y="1" z="-1"/>
        </transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle" id="left">
        <transform name="to_world">
            <rotate y="1" angle="90"/>
            <translate value="-1, 1, 0"/>
        </transform>
        <ref id="red"/>
    </shape>
    <shape type="rectangle" id="right">
        <transform name="to_world">
            <rotate y="1" angle="-90"/>
            <translate value="1, 1, 0"/>
        </transform>
        <ref id="green"/>
    </shape>

    <!-- The light: a 0.5 m x 0.4 m rectangle just below the ceiling, facing down. -->
    <shape type="rectangle" id="light">
        <transform name="to_world">
            <scale x="0.25" y="0.2"/>
            <rotate x="1" angle="90"/>
            <translate y="1.99"/>
        </transform>
        <bsdf type="twosided">
            <bsdf type="diffuse">
                <rgb name="reflectance" value="0.78"/>
            </bsdf>
        </bsdf>
        <emitter type="area">
            <rgb name="radiance" value="17, 12, 4"/>
        </emitter>
    </shape>

    <shape type="sphere">
        <point name="center" value="-0.42, 0.36, -0.15"/>
        <float name="radius" value="0.36"/>
        <ref id="white"/>
    </shape>

    <!-- The PLY block: shared vertices, so face_normals keeps Mitsuba's shading flat. -->
    <shape type="ply">
        <string name="filename" value="block.ply"/>
        <boolean name="face_normals" value="true"/>
        <transform name="to_world">
            <scale x="0.5" y="1.1" z="0.5"/>
            <rotate y="1" angle="$block_angle"/>
            <translate x="0.42" z="0.05"/>
        </transform>
        <bsdf type="twosided">
            <bsdf type="diffuse">
                <float name="reflectance" value="0.6"/>
            </bsdf>
        </bsdf>
    </shape>
</scene>
