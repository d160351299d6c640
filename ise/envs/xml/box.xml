<!-- Open box (SPEC §3, REFERENCE A§1.4): one box, one lid, two hidden lid mechanisms.
     The box and lid are metaworld's box.xml and boxtop.xml, inlined to recolour them. The lid body `lid` carries two slide
     joints, y and z, and no rotation. The environment writes their ranges at reset:
       lift:  z free [0, 0.4], y locked [0, 0]
       slide: y free [-0.3, 0], z locked [0, 0]
     so θ is a pure model-field write, applied after the neutral reset (nothing is recompiled).
     The limits are near-hard (solimplimit dmax 0.999, solreflimit 2 timesteps): see box.py.
     The two metal rails along the box's x-sides, extended 0.35 m towards -y on posts, are drawn in both
     modes: the lid either slides along them or lifts off them, and they show nothing of θ.
     Lid-box contacts are excluded: the joints alone carry the lid, so it cannot catch on the rim. -->
<mujoco>
    <compiler meshdir="{MW}/sawyer_xyz" texturedir="{MW}/sawyer_xyz"/>
    <include file="{MW}/scene/basic_scene.xml"/>
    <include file="{MW}/objects/assets/box_dependencies.xml"/>
    <include file="{MW}/objects/assets/xyz_base_dependencies.xml"/>
    <asset>
        <material name="lid_paint" rgba="0.9 0.6 0.2 1" shininess="0.3" specular="0.2"/>
    </asset>
    <default>
        <default class="rail">
            <geom type="box" rgba="0.62 0.62 0.66 1" contype="0" conaffinity="0" group="1"/>
        </default>
    </default>
    <worldbody>
        <include file="{MW}/objects/assets/xyz_base.xml"/>
        {CAMERA}
        <body name="boxbody" pos="0 0.725 0">
            <!-- metaworld's box.xml, inlined to colour it blue (the reference's lift box used box_blue) -->
            <body childclass="box_base" name="box">
                <geom name="box_viz" material="box_blue" mesh="bin" pos="0 0 0.03"/>
                <geom class="box_col" pos="0 -0.095 0.03" size="0.1 0.005 0.03" type="box" mass=".03"/>
                <geom class="box_col" pos="0 0.095 0.03" size="0.1 0.005 0.03" type="box" mass=".03"/>
                <geom class="box_col" pos="0.095 0 0.03" size="0.005 0.09 0.03" type="box" mass=".03"/>
                <geom class="box_col" pos="-0.095 0 0.03" size="0.005 0.09 0.03" type="box" mass=".03"/>
                <geom class="box_col" pos="0 0 0.005" size="0.1 0.1 0.005" type="box" mass=".03"/>
            </body>
            <geom name="rail_left" class="rail" pos="-0.11 -0.125 0.053" size="0.006 0.225 0.006"/>
            <geom name="rail_right" class="rail" pos="0.11 -0.125 0.053" size="0.006 0.225 0.006"/>
            <geom name="post_left" class="rail" pos="-0.11 -0.34 0.0235" size="0.006 0.006 0.0235"/>
            <geom name="post_right" class="rail" pos="0.11 -0.34 0.0235" size="0.006 0.006 0.0235"/>
        </body>
        <body name="lid" pos="0 0.725 0" childclass="box_base">
            <joint name="lid_y" type="slide" axis="0 1 0" range="-0.3 0" solreflimit="0.005 1" solimplimit="0.99 0.999 0.001"/>
            <joint name="lid_z" type="slide" axis="0 0 1" range="0 0.4" solreflimit="0.005 1" solimplimit="0.99 0.999 0.001"/>
            <body name="lid_frame" quat="1 0 0 1">
                <!-- metaworld's boxtop.xml, inlined to give the lid a colour that stands out on the table -->
                <body name="top_link" pos="0 0 0.075">
                    <geom name="lid_viz" material="lid_paint" mesh="boxtop" pos="0 0 -0.005" type="mesh"/>
                    <geom name="BoxHandleGeom" material="box_metal" euler="1.57 0 0" mesh="boxhandle" pos="0 0 0.082" type="mesh"/>
                    <geom class="top_col" pos="0.11 -0.0 -0.008" size="0.005 0.115 0.008" type="box" mass=".02"/>
                    <geom class="top_col" pos="0.0 -0.0 0.003" size="0.115 0.115 0.003" type="box" mass=".02"/>
                    <geom class="top_col" pos="-0.11 -0.0 -0.008" size="0.005 0.115 0.008" type="box" mass=".02"/>
                    <geom class="top_col" pos="0.0 -0.11 -0.008" size="0.115 0.005 0.008" type="box" mass=".02"/>
                    <geom class="top_col" pos="0.0 0.11 -0.008" size="0.115 0.005 0.008" type="box" mass=".02"/>
                    <geom class="top_col" euler="1.57 0.0 0.0" pos="0 0 0.082" size="0.008 0.05" type="capsule" mass=".05"/>
                    <geom class="top_col" pos="0 -0.05 0.043" size="0.008 0.035" type="capsule" mass=".05"/>
                    <geom class="top_col" pos="0 0.05 0.043" size="0.008 0.035" type="capsule" mass=".05"/>
                </body>
            </body>
        </body>
    </worldbody>
    <contact>
        <exclude body1="top_link" body2="box"/>
    </contact>
    <actuator>
        <position ctrllimited="true" ctrlrange="-1 1" joint="r_close" kp="400" user="1"/>
        <position ctrllimited="true" ctrlrange="-1 1" joint="l_close" kp="400" user="1"/>
    </actuator>
    <equality>
        <weld body1="mocap" body2="hand" solref="0.02 1"/>
    </equality>
</mujoco>
