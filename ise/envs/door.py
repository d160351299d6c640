"""Open door: the hidden parameter is the way the door opens, ``push`` (away from the robot) or ``pull``
(towards it); issue 24 part 2, the simulated analogue of the paper's real-robot door (§5.6).

The door is metaworld's (``doorlockB.xml``'s ``door_link``: panel, pull handle, hinge pins, their meshes,
materials and collision geoms), hung on a freestanding post instead of inside the safe, so that it can
swing both ways (``ise/envs/xml/door.xml``). θ writes the range of the hinge ``doorjoint`` at reset
(push: [0, 1.57], the free edge swinging to +y; pull: [−1.57, 0], to −y); the door starts closed at 0,
the edge of both ranges, so the first frame is the same for both modes and nothing visible tells them
apart. The hinge gets :mod:`ise.envs.faucet`'s near-hard limit (a blocked hand's mocap target runs on,
and with MuJoCo's default limit impedance the stop would give way visibly).

Success: the door opened ≥ ``SUCCESS_ANGLE`` (0.55 rad, 32°) the right way: pushed further, the free edge
meets the table's back wall (metaworld's ``RetainingWall``, y ≈ 0.98) at ~0.75 rad.
"""

from __future__ import annotations

import numpy as np

from ise.envs.base import SysIdEnv, move_towards
from ise.envs.faucet import LIMIT_SOLIMP, LIMIT_SOLREF, handle_angle

RANGES = {"push": (0.0, 1.57), "pull": (-1.57, 0.0)}
SIGNS = {"push": 1.0, "pull": -1.0}
HINGE_OFFSET = (-0.185, -0.1, 0.0)
"""The hinge (``door_link``'s origin) relative to the ``door`` body."""
DOOR_Z = 0.15  # the door's centre height above the table (metaworld's door body height)


def rotate(phi: float, p) -> np.ndarray:
    """``p`` (x, y in the door's frame) rotated by ``phi`` about +z."""
    c, s = np.cos(phi), np.sin(phi)
    return np.array([c * p[0] - s * p[1], s * p[0] + c * p[1]])


class OpenDoorEnv(SysIdEnv):
    """Open the door: success once its angle is ≥ 0.55 rad the way θ lets it open (module docstring)."""

    TASK = "open_door"
    XML = "door.xml"
    NEUTRAL = "pull"
    #: door x, y; hand start x, y, z (drawn from the seed only, never from θ)
    LAYOUT_LOW = (-0.06, 0.83, -0.10, 0.48, 0.22)
    LAYOUT_HIGH = (0.06, 0.86, 0.10, 0.56, 0.30)
    HAND_INIT = (0.0, 0.55, 0.25)  # replaced per seed from the layout
    SEGMENT = {"object": ("door_link",), "wrist": ("right_l6", "right_hand")}
    CAMERA_POS = (0.70, 0.32, 0.60)
    CAMERA_TARGET = (-0.02, 0.74, 0.16)
    CAMERA_FOVY = 45.0
    SUCCESS_ANGLE = 0.55

    def __init__(self, image_size: int = 128, max_steps: int = 500, background: str = "plain",
                 appearance: str = "default"):
        super().__init__(image_size=image_size, max_steps=max_steps, background=background, appearance=appearance)
        self._hinge = self.joint_id("doorjoint")
        self.model.jnt_solimp[self._hinge] = LIMIT_SOLIMP
        self.model.jnt_solref[self._hinge] = LIMIT_SOLREF
        self.origin = np.array([0.0, 0.9, DOOR_Z])

    def _place_objects(self, layout: np.ndarray) -> None:
        self.origin = np.array([layout[0], layout[1], DOOR_Z])
        self.model.body_pos[self.body_id("door")] = self.origin
        self.data.qpos[self.model.jnt_qposadr[self._hinge]] = 0.0
        self.hand_init_pos = np.array(layout[2:5], dtype=float)  # read by _reset_hand, which runs next

    def _apply_hidden(self, theta: str) -> None:
        self.model.jnt_range[self._hinge] = RANGES[theta]

    def angle(self) -> float:
        """The door's visible angle (rad, + = opened away from the robot)."""
        return handle_angle(self.data.body("door_link").xquat)

    def _visible_objects(self) -> dict[str, np.ndarray]:
        link = self.data.body("door_link")
        return {"pos": link.xpos.copy(), "quat": link.xquat.copy()}

    def _update_success(self) -> bool:
        return bool(SIGNS[self.hidden] * self.angle() >= self.SUCCESS_ANGLE)


class OpenDoorPolicy:
    """Open the door the guessed way, closed loop on its visible angle φ.

    ``pull``: the closed gripper goes down behind the handle's grip bar, beyond the panel's free edge,
    and drags the bar round the hinge towards the robot. ``push``: it goes down in front of the panel,
    between the handle and the top edge, and presses the panel round the hinge away from the robot.
    In both the hand tracks its contact point rotated to φ ± ``LEAD``, so it drives the door along its
    arc instead of along a chord; it aims no further than ``STOP``. A wrong guess meets the stop: the
    door does not move, and the hand keeps pressing until the horizon.
    """

    #: contact point in the door's frame (x along the panel from the hinge, y its normal, − towards the
    #: robot) and tcp height (pads' lower edge) relative to the door's centre
    CONTACT = {
        "pull": ((0.42, -0.055), -0.04),  # behind the grip bar (y −0.097 … −0.01), past the panel's edge (0.365)
        "push": ((0.24, -0.045), 0.04),  # 3.5 cm in front of the panel, above the handle (top 0.023)
    }
    CLEAR = 0.16  # tcp above the door's centre while moving over it (top edge 0.123, pads 9 cm tall)
    LEAD = 0.35  # rad
    STOP = 0.85  # rad

    def __init__(self, guess: str):
        if guess not in RANGES:
            raise ValueError(f"guess must be 'push' or 'pull', got {guess!r}")
        self.guess = guess
        self.sign = SIGNS[guess]
        self.point, self.dz = self.CONTACT[guess]
        self.phase = 0

    def _target(self, hinge: np.ndarray, phi: float, dz: float) -> np.ndarray:
        return np.array([*(hinge[:2] + rotate(phi, self.point)), hinge[2] + dz])

    def __call__(self, env: SysIdEnv) -> np.ndarray:
        s = env.visible_state()
        hand, hinge = s["hand"], s["pos"]
        phi = handle_angle(s["quat"])
        if self.phase == 0:
            target = self._target(hinge, phi, self.CLEAR)
            if np.linalg.norm(hand - target) < 0.015:
                self.phase = 1
        if self.phase == 1:
            target = self._target(hinge, phi, self.dz)
            if abs(hand[2] - target[2]) < 0.01:
                self.phase = 2
        if self.phase == 2:
            aim = float(np.clip(self.sign * phi + self.LEAD, 0.0, self.STOP))
            target = self._target(hinge, self.sign * aim, self.dz)
        return np.array([*move_towards(hand, target, 10.0), 1.0])
