<!-- Slide brick: a ramp with a red segment of hidden friction and a frictionless wooden segment, a gray
     target band and a heavy brick (SPEC §3, REFERENCE A§1.3). The bodies are generated in
     ise/envs/brick.py (ramp_xml) from the ramp geometry and substituted in memory. -->
<mujoco>
    <compiler meshdir="{MW}/sawyer_xyz" texturedir="{MW}/sawyer_xyz"/>
    <include file="{MW}/scene/basic_scene.xml"/>
    <include file="{MW}/objects/assets/xyz_base_dependencies.xml"/>
    <worldbody>
        <include file="{MW}/objects/assets/xyz_base.xml"/>
        {CAMERA}
        {RAMP}
    </worldbody>
    <actuator>
        <position ctrllimited="true" ctrlrange="-1 1" joint="r_close" kp="400" user="1"/>
        <position ctrllimited="true" ctrlrange="-1 1" joint="l_close" kp="400" user="1"/>
    </actuator>
    <equality>
        <weld body1="mocap" body2="hand" solref="{WELD_SOLREF} 1"/>
    </equality>
</mujoco>
