"""Turn faucet: the hidden parameter is the direction the handle turns, ``open`` or ``close``
(design §3, design §A1.5).

Open is counter-clockwise seen from above (positive hinge angle: the handle tip, which starts pointing
at the robot (−y), swings towards +x); close is clockwise (towards −x). The reference code blocked the
wrong direction with an invisible 1000 kg box beside the handle; here the stop is at the hinge itself:
θ writes the range of ``knob_Joint_1`` at reset (open: [0, 1.57], close: [−1.57, 0]). The handle
starts at 0, the edge of both ranges, so the first frame is the same for both directions.

MuJoCo quirk: a joint limit is soft, and a blocked hand's mocap target runs on at up to 1 cm per step,
so the weld presses ever harder. With the default limit impedance (solimp dmax 0.95) the stop would
give way visibly; the hinge gets a near-hard limit (solimp 0.99/0.999, solref 0.005 s = 2 timesteps),
written once at construction (the joint is defined inside metaworld's faucet.xml).
"""

from __future__ import annotations

import numpy as np

from ise.envs.base import SysIdEnv, move_towards

RANGES = {"open": (0.0, 1.57), "close": (-1.57, 0.0)}
HANDLE_LENGTH = 0.175  # hinge to the handle tip (metaworld's handleStart* sites sit at radius 0.175)
LIMIT_SOLIMP = (0.99, 0.999, 0.001, 0.5, 2.0)
LIMIT_SOLREF = (0.005, 1.0)


def handle_angle(quat: np.ndarray) -> float:
    """Hinge angle (rad, + = counter-clockwise from above) of a body rotated about world z only."""
    w, _, _, z = np.asarray(quat, dtype=float)
    return float(2.0 * np.arctan2(z, w))


class TurnFaucetEnv(SysIdEnv):
    """Turn the faucet handle: success when its tip is within 0.07 m of the direction's target,
    ``base + (±0.175, 0, 0.125)`` (+ open, − close), i.e. the handle turned ≳ 67° the right way."""

    TASK = "turn_faucet"
    XML = "faucet.xml"
    NEUTRAL = "open"
    #: faucet base x, y; hand start x, y, z (drawn from the seed only, never from θ)
    LAYOUT_LOW = (-0.1, 0.80, -0.15, 0.55, 0.20)
    LAYOUT_HIGH = (0.1, 0.85, 0.15, 0.65, 0.30)
    HAND_INIT = (0.0, 0.6, 0.25)  # replaced per seed from the layout
    SEGMENT = {"object": ("faucet_link2",), "wrist": ("right_l6", "right_hand")}
    CAMERA_POS = (0.0, 1.45, 0.75)
    CAMERA_TARGET = (0.0, 0.74, 0.16)
    CAMERA_FOVY = 45.0
    SUCCESS_RADIUS = 0.07
    HANDLE_Z = 0.125  # handle axis height above the base: faucet_link2 at 0.124, handle geoms at +0.001

    def __init__(self, image_size: int = 128, max_steps: int = 500, background: str = "plain",
                 appearance: str = "default"):
        super().__init__(image_size=image_size, max_steps=max_steps, background=background, appearance=appearance)
        self._hinge = self.joint_id("knob_Joint_1")
        self.model.jnt_solimp[self._hinge] = LIMIT_SOLIMP
        self.model.jnt_solref[self._hinge] = LIMIT_SOLREF
        self.base = np.array([0.0, 0.8, 0.0])

    def _place_objects(self, layout: np.ndarray) -> None:
        self.base = np.array([layout[0], layout[1], 0.0])
        self.model.body_pos[self.body_id("faucetBase")] = self.base
        self.data.qpos[self.model.jnt_qposadr[self._hinge]] = 0.0
        self.hand_init_pos = np.array(layout[2:5], dtype=float)  # read by _reset_hand, which runs next

    def _apply_hidden(self, theta: str) -> None:
        self.model.jnt_range[self._hinge] = RANGES[theta]

    def tip(self) -> np.ndarray:
        """World position of the handle tip (the end of the red capsule's axis)."""
        link = self.data.body("faucet_link2")
        return link.xpos + link.xmat.reshape(3, 3) @ np.array([0.0, -HANDLE_LENGTH, 0.001])

    def _visible_objects(self) -> dict[str, np.ndarray]:
        link = self.data.body("faucet_link2")
        return {"pos": link.xpos.copy(), "quat": link.xquat.copy(), "tip": self.tip()}

    def target(self) -> np.ndarray:
        """The direction's target for the tip (for success and tests; policies never call it)."""
        sign = 1.0 if self.hidden == "open" else -1.0
        return self.base + np.array([sign * HANDLE_LENGTH, 0.0, self.HANDLE_Z])

    def _update_success(self) -> bool:
        return bool(np.linalg.norm(self.tip() - self.target()) <= self.SUCCESS_RADIUS)


class TurnFaucetPolicy:
    """Push the handle round in the guessed direction (design §A2, ``SawyerFaucetOpen/CloseV2Policy``).

    Phases: rise to above the pre-contact point (beside the red capsule, at radius ``RADIUS``, on the
    side opposite the turn), descend to handle height with the gripper closed, then push: closed loop
    on the handle's visible angle φ, the hand tracks the pre-contact point of angle φ + ``LEAD``, so it
    drives the handle round its arc instead of along a chord.
    """

    RADIUS = 0.14  # contact radius on the red capsule (it spans 0.065–0.175 from the hinge)
    SIDE = 0.042  # capsule radius 0.017 + half a pad 0.015 + 1 cm clearance
    LEAD = 0.35  # rad
    STOP = 1.45  # rad: aim no further than this (the target is at 1.57; success needs ≳ 1.17)
    DZ = -0.02  # tcp (pads' lower edge) below the handle axis: the 9 cm pads cover the capsule

    def __init__(self, guess: str):
        if guess not in ("open", "close"):
            raise ValueError(f"guess must be 'open' or 'close', got {guess!r}")
        self.guess = guess
        self.sign = 1.0 if guess == "open" else -1.0
        self.phase = 0

    def _point(self, hinge: np.ndarray, phi: float) -> np.ndarray:
        u = np.array([np.sin(phi), -np.cos(phi), 0.0])  # hinge → tip
        t = self.sign * np.array([np.cos(phi), np.sin(phi), 0.0])  # direction of the turn
        p = hinge + self.RADIUS * u - self.SIDE * t
        p[2] = hinge[2] + 0.001 + self.DZ
        return p

    def __call__(self, env: SysIdEnv) -> np.ndarray:
        s = env.visible_state()
        hand, hinge = s["hand"], s["pos"]
        phi = handle_angle(s["quat"])
        if self.phase == 0:
            target = self._point(hinge, phi) + [0.0, 0.0, 0.1]
            if np.linalg.norm(hand[:2] - target[:2]) < 0.012:
                self.phase = 1
        if self.phase == 1:
            target = self._point(hinge, phi)
            if abs(hand[2] - target[2]) < 0.01:
                self.phase = 2
        if self.phase == 2:
            aim = float(np.clip(self.sign * phi + self.LEAD, 0.0, self.STOP))
            target = self._point(hinge, self.sign * aim)
        return np.array([*move_towards(hand, target, 10.0), 1.0])
