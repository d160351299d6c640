<!-- Turn faucets (issue 23): three copies of metaworld's faucet (ise/envs/faucets.py writes them into
     {FAUCETS}, names prefixed f0_ / f1_ / f2_), each in a body `f<k>_base` placed per layout. The hidden
     directions are stops at the hinges `f<k>_knob_Joint_1`, written at reset, as in faucet.xml. -->
<mujoco>
    <compiler meshdir="{MW}/sawyer_xyz" texturedir="{MW}/sawyer_xyz"/>
    <include file="{MW}/scene/basic_scene.xml"/>
    <include file="{MW}/objects/assets/faucet_dependencies.xml"/>
    <include file="{MW}/objects/assets/xyz_base_dependencies.xml"/>
    <worldbody>
        <include file="{MW}/objects/assets/xyz_base.xml"/>
        {CAMERA}
        {FAUCETS}
    </worldbody>
    <actuator>
        <position ctrllimited="true" ctrlrange="-1 1" joint="r_close" kp="400" user="1"/>
        <position ctrllimited="true" ctrlrange="-1 1" joint="l_close" kp="400" user="1"/>
    </actuator>
    <equality>
        <weld body1="mocap" body2="hand" solref="0.02 1"/>
    </equality>
</mujoco>
