<!-- Push bar / pick bar: a point mass on a massless rod (SPEC §3, REFERENCE A§1.1–1.2).
     The rod's body origin is its visible centre. The explicit <inertial> makes the geoms massless;
     the environment moves the inertial frame (body_ipos) to the hidden COM at reset. The non-zero
     compile-time offset keeps MuJoCo from flagging the body "sameframe"/"simple", which would make it
     ignore a run-time body_ipos. The rod's contact priority makes its own friction and condim 3 (no
     torsional friction) govern its contacts with the gripper pads, so an off-COM grasp pivots. -->
<mujoco>
    <compiler meshdir="{MW}/sawyer_xyz" texturedir="{MW}/sawyer_xyz"/>
    <include file="{MW}/scene/basic_scene.xml"/>
    <include file="{MW}/objects/assets/xyz_base_dependencies.xml"/>
    <worldbody>
        <include file="{MW}/objects/assets/xyz_base.xml"/>
        {CAMERA}
        <body name="bar" pos="0 0.65 0.02">
            <freejoint name="bar_joint"/>
            <inertial pos="0.001 0 0" mass="{MASS}" diaginertia="8.8e-4 8.8e-4 8.8e-4"/>
            <geom name="rod" type="box" size="0.2 0.02 0.02" rgba="0.85 0.55 0.15 1" friction="{FRICTION} 0.005 0.0001"
                  condim="3" priority="1" contype="1" conaffinity="1" group="1"/>
        </body>
        <body name="goal" pos="0 0.85 0">
            <geom name="goal_marker" type="cylinder" size="0.03 0.0005" rgba="0.1 0.7 0.2 1"
                  contype="0" conaffinity="0" group="{GOAL_GROUP}"/>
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
