"""Slide brick: the hidden parameter is the friction of the ramp's red segments (design §3).

A heavy brick (100 kg, frictionless itself) sits near the foot of a ramp pitched α = 0.1813 rad
(≈10.4°). The lower, red segment has friction θ ∈ [0.24, 0.40] (always > tan α ≈ 0.183, so the brick
rests on it); the upper, wooden segment is frictionless. The policy pushes the brick up onto the wood
and retreats once the brick's height exceeds its guess ``highest``; the brick slides back, gains
speed on the wood and brakes on the red segment with deceleration g(θ cos α − sin α). It must come to
rest inside the gray band. Where it stops depends on the release height *and* on θ, so the right push
height depends on the friction: too low and the brick stops above the band, too high and it slides
past it. The correct height is found by a friction × height sweep (``ise.envs.calibration``).

Contact friction: MuJoCo uses the larger friction of two geoms unless one has higher ``priority``.
The slabs have priority 2 (their friction rules the brick–ramp contact), the brick priority 1 with
friction 0 (so the gripper pads, friction 2, push it frictionlessly, as in the reference where the
pads' friction was zeroed by numeric geom id).
"""

from __future__ import annotations

import numpy as np

from ise.envs.base import SysIdEnv, move_towards

ALPHA = 0.1813  # ramp pitch (rad), design §A1.3
U = np.array([np.cos(ALPHA), 0.0, np.sin(ALPHA)])  # up-slope unit vector
N = np.array([-np.sin(ALPHA), 0.0, np.cos(ALPHA)])  # ramp normal
FOOT = np.array([-0.45, 0.70, 0.0])  # where the ramp surface meets the table
RED_LEN = 0.44  # along-slope length of the red (friction θ) segment, m
WOOD_LEN = 0.42  # along-slope length of the frictionless wooden segment, m
BRICK_HALF = (0.05, 0.10, 0.05)
START_S = 0.055  # along-slope position of the brick centre at reset
BAND = (0.14, 0.24)  # along-slope range of the brick centre that counts as "in the band"
SLAB_HALF_T = 0.01
BRICK_MASS = 100.2  # kg: heavy, so the hand's push is nearly kinematic


def _box_inertia(mass: float, half) -> tuple[float, float, float]:
    a, b, c = half
    return (mass / 3 * (b * b + c * c), mass / 3 * (a * a + c * c), mass / 3 * (a * a + b * b))


def _fmt(v) -> str:
    return " ".join(f"{x:.6f}" for x in v)


def ramp_xml() -> str:
    """Bodies of the ramp, the gray target band and the brick (substituted into brick.xml)."""
    euler = f"0 {-ALPHA:.6f} 0"

    def slab(name, s0, s1, material, extra=""):
        centre = FOOT + 0.5 * (s0 + s1) * U - SLAB_HALF_T * N
        return (
            f'<geom name="{name}" type="box" pos="{_fmt(centre)}" euler="{euler}" '
            f'size="{0.5 * (s1 - s0):.6f} 0.2 {SLAB_HALF_T}" {material} priority="2" condim="3" '
            f'contype="1" conaffinity="1" group="1" {extra}/>'
        )

    band_mid = 0.5 * (BAND[0] + BAND[1])
    band_half = 0.5 * (BAND[1] - BAND[0])  # the strip marks where the brick's centre must rest
    band_pos = FOOT + band_mid * U + 0.0008 * N
    top = FOOT + (RED_LEN + WOOD_LEN) * U
    brick_pos = FOOT + START_S * U + (BRICK_HALF[2] + 0.0005) * N
    return f"""
        <body name="ramp" pos="0 0 0">
            {slab("ramp_red", 0.0, RED_LEN, 'rgba="0.75 0.12 0.10 1"', 'friction="0.32 0.005 0.0001"')}
            {slab("ramp_wood", RED_LEN, RED_LEN + WOOD_LEN, 'rgba="0.93 0.82 0.62 1"', 'friction="0 0 0"')}
            <geom name="band" type="box" pos="{_fmt(band_pos)}" euler="{euler}" size="{band_half:.6f} 0.2 0.0005"
                  rgba="0.55 0.55 0.55 1" contype="0" conaffinity="0" group="1"/>
            <geom name="ramp_post" type="box" pos="{top[0] - 0.01:.6f} 0.70 {0.5 * top[2]:.6f}" size="0.01 0.19 {0.5 * top[2]:.6f}"
                  rgba="0.45 0.45 0.45 1" contype="0" conaffinity="0" group="1"/>
        </body>
        <body name="brick" pos="{_fmt(brick_pos)}" euler="{euler}">
            <freejoint name="brick_joint"/>
            <!-- explicit inertial: metaworld's compiler settings count only geom groups 4–5 for inertia -->
            <inertial pos="0 0 0" mass="{BRICK_MASS}" diaginertia="{_fmt(_box_inertia(BRICK_MASS, BRICK_HALF))}"/>
            <geom name="brick_geom" type="box" size="{_fmt(BRICK_HALF)}" rgba="0.20 0.45 0.80 1"
                  friction="0 0 0" priority="1" condim="3" contype="1" conaffinity="1" group="1"/>
        </body>"""


class SlideBrickEnv(SysIdEnv):
    """Push the brick up the ramp so that it slides back and rests inside the gray band."""

    TASK = "slide_brick"
    XML = "brick.xml"
    NEUTRAL = 0.32
    HAND_INIT = (-0.50, 0.70, 0.15)
    HAND_LOW = (-0.60, 0.40, 0.0)
    HAND_HIGH = (0.5, 1.0, 0.5)
    LAYOUT_LOW = (-0.01, -0.01)  # along-slope and y jitter of the brick start
    LAYOUT_HIGH = (0.01, 0.01)
    SEGMENT = {"object": ("brick",), "wrist": ("right_l6", "right_hand")}
    CAMERA_POS = (-0.03, 1.60, 0.50)  # across the table: the ramp's profile, the arm behind the brick
    CAMERA_TARGET = (-0.03, 0.70, 0.08)
    CAMERA_FOVY = 62.0
    REST_SPEED = 0.005  # m/s: the brick is "at rest" below this speed
    # A stiffer mocap weld than metaworld's 0.02 s: pushing 100 kg up the red segment otherwise
    # stretches the weld ~9 cm, and the hand keeps pushing for that long after the policy retreats,
    # which couples the release to the friction the brick was pushed over.
    XML_VARS = {"RAMP": ramp_xml(), "WELD_SOLREF": "0.005"}

    def _place_objects(self, layout: np.ndarray) -> None:
        pos = FOOT + (START_S + layout[0]) * U + (BRICK_HALF[2] + 0.0005) * N
        pos[1] += layout[1]
        quat = np.array([np.cos(-ALPHA / 2), 0.0, np.sin(-ALPHA / 2), 0.0])
        qadr = self.model.jnt_qposadr[self.joint_id("brick_joint")]
        self.data.qpos[qadr : qadr + 7] = [*pos, *quat]
        self.latched = False

    def _apply_hidden(self, theta: float) -> None:
        self.model.geom_friction[self.geom_id("ramp_red"), 0] = float(theta)

    def along_slope(self) -> float:
        """Along-slope position (m from the foot) of the brick centre."""
        return float(np.dot(self.data.body("brick").xpos - FOOT, U))

    def _visible_objects(self) -> dict[str, np.ndarray]:
        b = self.data.body("brick")
        return {"pos": b.xpos.copy(), "quat": b.xquat.copy()}

    def _update_success(self) -> bool:
        s = self.along_slope()
        if s > RED_LEN:  # the brick has been pushed onto the wood: latch
            self.latched = True
        speed = float(np.linalg.norm(self.data.qvel[self.model.jnt_dofadr[self.joint_id("brick_joint")] :][:3]))
        return self.latched and BAND[0] <= s <= BAND[1] and speed < self.REST_SPEED


class SlideBrickPolicy:
    """Push the brick up the slope until its height exceeds ``guess``, then retreat (design §A2).

    Phases: go behind the brick (down-slope side) at a safe height, descend, push up the slope at a
    fixed speed, and once the brick centre is higher than ``guess`` (latched) lift the hand clear of
    the brick's way back down.
    """

    SPEED = 1.0  # fraction of the 1 cm/step maximum while pushing

    def __init__(self, guess: float):
        self.guess = float(guess)
        self.phase = 0

    def __call__(self, env: SysIdEnv) -> np.ndarray:
        s = env.visible_state()
        hand, brick = s["hand"], s["pos"]
        behind = brick - (BRICK_HALF[0] + 0.03) * U - 0.025 * N
        if self.phase == 0:
            target = behind + np.array([0.0, 0.0, 0.12])
            if np.linalg.norm(hand - target) < 0.015:
                self.phase = 1
        if self.phase == 1:
            target = behind
            if np.linalg.norm(hand - target) < 0.01:
                self.phase = 2
        if self.phase == 2:
            if brick[2] > self.guess:
                self.phase = 3
                self.retreat = hand + np.array([-0.10, 0.0, 0.2])
            else:
                target = hand + 0.05 * U
                target[1] = brick[1]
                return np.array([*move_towards(hand, target, 10.0) * self.SPEED, -1.0])
        if self.phase == 3:
            target = self.retreat
        return np.array([*move_towards(hand, target, 10.0), -1.0])
