<!-- Open door (issue 24 part 2): metaworld's door (the `door_link` of doorlockB.xml: its panel, handle
     and hinge pins, meshes, materials and collision geoms as there) hung on a freestanding hinge post
     instead of inside the safe, so that it can swing both ways: towards the robot (pull) or away from it
     (push). The hinge `doorjoint` (axis +z) is compiled with both ways open; the environment writes
     its range at reset (pull: [-1.57, 0], push: [0, 1.57]), an invisible stop at the hinge, as the
     faucet's. The door starts closed at 0, the edge of both ranges, so the first frame is the same for
     both modes. No frame beside the free edge, no stop strip: nothing visible tells the two apart. -->
<mujoco>
    <compiler meshdir="{MW}/sawyer_xyz" texturedir="{MW}/sawyer_xyz"/>
    <include file="{MW}/scene/basic_scene.xml"/>
    <include file="{MW}/objects/assets/doorlock_dependencies.xml"/>
    <include file="{MW}/objects/assets/xyz_base_dependencies.xml"/>
    <worldbody>
        <include file="{MW}/objects/assets/xyz_base.xml"/>
        {CAMERA}
        <body name="door" pos="0 0.8 0.15">
            <body childclass="dl_base" name="door_post">
                <!-- the post the door hangs on, left of the hinge, from the table to above the door -->
                <geom material="dl_metal2" type="box" pos="-0.222 -0.1 0.005" size="0.018 0.018 0.155"/>
                <geom class="dl_col" type="box" pos="-0.222 -0.1 0.005" size="0.018 0.018 0.155"/>
                <geom material="dl_metal2" type="box" pos="-0.222 -0.1 -0.145" size="0.06 0.06 0.005"/>
                <body name="door_link" pos="-0.185 -0.1 0">
                    <joint name="doorjoint" type="hinge" axis="0 0 1" range="-1.57 1.57"/>
                    <geom material="dl_metal2" mesh="door" pos="0.185 0 0"/>
                    <geom name="handle" material="dl_metal" euler="1.57 0 0" mesh="door_handle" pos="0.325 -0.062 0"/>
                    <geom material="dl_metal" mesh="handle_base" pos="0.325 -0.006 0"/>
                    <geom material="dl_metal" pos="0 0 .07" size="0.013 .045" type="cylinder"/>
                    <geom material="dl_metal" pos="0 0 -.07" size="0.013 .045" type="cylinder"/>
                    <geom class="dl_col" euler="1.57 0 0" pos="0.325 -0.006 0" size="0.028 0.012" type="cylinder"/>
                    <geom class="dl_col" euler="1.57 0 0" pos="0.325 -0.065 0" size="0.013 0.047" type="cylinder"/>
                    <geom class="dl_col" euler="0 1.57 0" pos="0.381 -0.12 0" size="0.019 0.075" type="cylinder"/>
                    <geom class="dl_col" euler="0 1.57 0" pos="0.395 -0.12 0" size="0.023 0.054" type="cylinder"/>
                    <geom class="dl_col" pos="0.185 0.0 0.0" size="0.18 0.01 0.123" type="box"/>
                </body>
            </body>
        </body>
    </worldbody>
    <actuator>
        <position ctrllimited="true" ctrlrange="-1 1" joint="r_close" kp="400" user="1"/>
        <position ctrllimited="true" ctrlrange="-1 1" joint="l_close" kp="400" user="1"/>
    </actuator>
    <equality>
        <weld body1="mocap" body2="hand" solref="0.02 1"/>
    </equality>
</mujoco>
