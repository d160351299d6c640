"""Open box: the hidden parameter is the lid's mechanism, ``lift`` or ``slide`` (design §3, design §A1.4).

The reference code used two environments (``box-open``, ``box-slide``) whose lids look alike; the slide
box's rails hook the lid so it can only slide. Here one model holds both mechanisms: the lid body has
a y and a z slide joint (no rotation), and θ writes their ranges at reset (see
``xml/box.xml``). The wrong-mode policy jams: the lift policy pulls on a lid that cannot rise, the slide
policy pushes a lid that cannot slide.

MuJoCo quirk: a joint limit is a soft constraint, and a stuck hand's mocap target runs on at up to
1 cm per step, so the weld presses the hand into the handle ever harder. With MuJoCo's default limit
impedance (solimp dmax 0.95) the "locked" joint gives way by ~1.3 cm under that load (armature does
not help: softness is set in acceleration space). Both joints therefore have near-hard limits
(``solimplimit`` 0.99/0.999, ``solreflimit`` 0.005 s = 2 timesteps, in the XML): the lock yields < 1 mm.
"""

from __future__ import annotations

import numpy as np

from ise.envs.base import SysIdEnv, move_towards

#: joint ranges per mode: (y range, z range) of the lid's slide joints (m)
RANGES = {"lift": ((0.0, 0.0), (0.0, 0.4)), "slide": ((-0.3, 0.0), (0.0, 0.0))}
HANDLE_Z = 0.157  # handle bar height above the lid body origin (boxtop: 0.075 + 0.082)


class OpenBoxEnv(SysIdEnv):
    """Open the box: lift the lid 0.3 m, or slide it 0.20 m along −y, whichever its mechanism allows.

    Success: the lid's body position within 0.08 m of its mode's target (design §A1.4).
    """

    TASK = "open_box"
    XML = "box.xml"
    NEUTRAL = "lift"
    LAYOUT_LOW = (-0.1, 0.70)  # box (and lid) x, y
    LAYOUT_HIGH = (0.1, 0.75)
    HAND_INIT = (0.0, 0.6, 0.2)  # reference: (0, 0.6, 0.2)
    SEGMENT = {"object": ("top_link",), "wrist": ("right_l6", "right_hand")}
    CAMERA_POS = (1.0, 0.5, 0.52)
    CAMERA_TARGET = (0.0, 0.60, 0.22)
    CAMERA_FOVY = 45.0
    SUCCESS_RADIUS = 0.08
    OFFSETS = {"lift": np.array([0.0, 0.0, 0.3]), "slide": np.array([0.0, -0.20, 0.0])}

    def __init__(self, image_size: int = 128, max_steps: int = 500, background: str = "plain",
                 appearance: str = "default"):
        super().__init__(image_size=image_size, max_steps=max_steps, background=background, appearance=appearance)
        self._jy, self._jz = self.joint_id("lid_y"), self.joint_id("lid_z")
        self.lid_start = np.zeros(3)

    def _place_objects(self, layout: np.ndarray) -> None:
        x, y = float(layout[0]), float(layout[1])
        self.model.body_pos[self.body_id("boxbody")] = [x, y, 0.0]
        self.model.body_pos[self.body_id("lid")] = [x, y, 0.0]
        for j in (self._jy, self._jz):
            self.data.qpos[self.model.jnt_qposadr[j]] = 0.0
        self.lid_start = np.array([x, y, 0.0])

    def _apply_hidden(self, theta: str) -> None:
        # Only joint ranges change: nothing drawn depends on θ, and the lid sits at qpos 0, inside both
        # modes' ranges, so writing them after the neutral settle moves nothing.
        for j, rng in zip((self._jy, self._jz), RANGES[theta]):
            self.model.jnt_range[j] = rng

    def lid_pos(self) -> np.ndarray:
        return self.data.body("lid").xpos.copy()

    def _visible_objects(self) -> dict[str, np.ndarray]:
        lid = self.data.body("lid")
        pos = lid.xpos.copy()
        return {"pos": pos, "quat": lid.xquat.copy(), "handle": pos + np.array([0.0, 0.0, HANDLE_Z])}

    def target(self) -> np.ndarray:
        """The mode's target for the lid (for success and tests; policies never call it)."""
        return self.lid_start + self.OFFSETS[self.hidden]

    def _update_success(self) -> bool:
        return bool(np.linalg.norm(self.lid_pos() - self.target()) < self.SUCCESS_RADIUS)


class OpenBoxPolicy:
    """Scripted opener for a guessed mode (design §A2, ``SawyerBoxOpenV2Policy``/``BoxSlideV2Policy``).

    ``lift``: above the handle, descend, close the gripper on the bar, rise 0.30 m.
    ``slide``: above a point 4 cm behind (+y of) the handle bar, descend to bar height with the
    gripper closed, then push along −y until the hand is 0.24 m from where the handle started.
    """

    #: tcp height relative to the handle bar's axis. The tcp (fingertip sites) sits at the pads' lower
    #: edge and the pads reach 9 cm up, so 2.5 cm below the bar puts the bar well inside the pads.
    GRASP_DZ = -0.025
    LIFT = 0.30
    BEHIND = 0.04
    PUSH = 0.24
    PUSH_SPEED = 0.6

    def __init__(self, guess: str):
        if guess not in ("lift", "slide"):
            raise ValueError(f"guess must be 'lift' or 'slide', got {guess!r}")
        self.guess = guess
        self.phase = 0
        self.start = None
        self.closed_steps = 0

    def __call__(self, env: SysIdEnv) -> np.ndarray:
        s = env.visible_state()
        hand = s["hand"]
        if self.start is None:
            self.start = s["handle"].copy()
        h = self.start
        if self.guess == "lift":
            return self._lift(hand, h)
        return self._slide(hand, h)

    def _lift(self, hand, h) -> np.ndarray:
        grip = -1.0
        if self.phase == 0:
            target = np.array([h[0], h[1], h[2] + 0.08])
            if np.linalg.norm(hand[:2] - target[:2]) < 0.01:
                self.phase = 1
        if self.phase == 1:
            target = np.array([h[0], h[1], h[2] + self.GRASP_DZ])
            if abs(hand[2] - target[2]) < 0.008:
                self.phase = 2
        if self.phase == 2:
            target = np.array([h[0], h[1], h[2] + self.GRASP_DZ])
            grip = 1.0
            self.closed_steps += 1
            if self.closed_steps > 12:
                self.phase = 3
        if self.phase == 3:
            target = np.array([h[0], h[1], h[2] + self.GRASP_DZ + self.LIFT])
            grip = 1.0
        return np.array([*move_towards(hand, target, 10.0), grip])

    def _slide(self, hand, h) -> np.ndarray:
        behind = np.array([h[0], h[1] + self.BEHIND, h[2] + self.GRASP_DZ])
        if self.phase == 0:
            target = behind + [0.0, 0.0, 0.08]
            if np.linalg.norm(hand[:2] - target[:2]) < 0.01:
                self.phase = 1
        if self.phase == 1:
            target = behind
            if abs(hand[2] - target[2]) < 0.008:
                self.phase = 2
        if self.phase == 2:
            target = np.array([h[0], h[1] - self.PUSH, h[2] + self.GRASP_DZ])
            return np.array([*move_towards(hand, target, 10.0) * self.PUSH_SPEED, 1.0])
        return np.array([*move_towards(hand, target, 10.0), 1.0])
