<!-- Turn faucet (SPEC §3, REFERENCE A§1.5): metaworld's faucet, unchanged, in a body `faucetBase`
     (as sawyer_faucet.xml includes it). The handle link `faucet_link2` turns on the hinge
     `knob_Joint_1` (axis +z, compiled range ±1.57). The hidden direction is a stop at the hinge: the
     environment writes the hinge range at reset (open: [0, 1.57], close: [-1.57, 0]), so the handle
     turns one way only. Nothing θ-dependent is drawn, and metaworld's goal sites are not added. -->
<mujoco>
    <compiler meshdir="{MW}/sawyer_xyz" texturedir="{MW}/sawyer_xyz"/>
    <include file="{MW}/scene/basic_scene.xml"/>
    <include file="{MW}/objects/assets/faucet_dependencies.xml"/>
    <include file="{MW}/objects/assets/xyz_base_dependencies.xml"/>
    <worldbody>
        <include file="{MW}/objects/assets/xyz_base.xml"/>
        {CAMERA}
        <body name="faucetBase" pos="0 0.8 0">
            <include file="{MW}/objects/assets/faucet.xml"/>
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
