"""Turn faucets: three faucet handles in a row, each turning one way only (issue 23; the paper's appendix
"three faucets in sequence", 2³ = 8 modes).

θ is a three-letter mode, one letter per faucet from left (−x) to right: ``o`` open (counter-clockwise
seen from above, the handle tip swinging towards +x) or ``c`` close (clockwise); e.g. ``"oco"``. Each
faucet is :mod:`ise.envs.faucet`'s: metaworld's asset with the stop at its hinge (θ's letter writes the
hinge range at reset; the handle starts at 0, the edge of both ranges, so the first frame is the same
for all 8 modes), with the near-hard limit of that module. The middle faucet stands 10 cm further back
than the outer two, so a turned handle never meets its neighbour's or the hand pushing it.

The scripted policy takes a three-letter guess and turns the faucets left to right, each with
:class:`ise.envs.faucet.TurnFaucetPolicy`'s closed loop, rising above the handles between faucets; at
the first faucet whose handle does not follow (a jam: the guessed direction is blocked) it stops and
holds. So a failure video shows which faucet jammed and how far the sequence got. Success: all three
handle tips within 7 cm of their direction's targets at once.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ise.envs.base import SysIdEnv, metaworld_assets, move_towards
from ise.envs.faucet import HANDLE_LENGTH, LIMIT_SOLIMP, LIMIT_SOLREF, RANGES, TurnFaucetPolicy, handle_angle

N_FAUCETS = 3
LETTERS = {"o": "open", "c": "close"}
OFFSETS = ((-0.34, 0.0), (0.0, 0.10), (0.34, 0.0))
"""Faucet bases relative to the layout's origin (x, y): 34 cm apart, the middle one 10 cm further back."""


def faucet_bodies() -> str:
    """MJCF of the three faucets: metaworld's faucet body once per faucet, its names prefixed ``f<k>_``."""
    body = Path(metaworld_assets(), "objects", "assets", "faucet.xml").read_text()
    body = re.sub(r"</?mujocoinclude>", "", body)
    out = []
    for k in range(N_FAUCETS):
        named = re.sub(r'name="([^"]+)"', lambda m: f'name="f{k}_{m.group(1)}"', body)
        out.append(f'<body name="f{k}_base" pos="0 0.8 0">{named}</body>')
    return "\n".join(out)


class TurnFaucetsEnv(SysIdEnv):
    """Three faucets turned in sequence; θ one of the 8 three-letter modes (module docstring)."""

    TASK = "turn_faucets"
    XML = "faucets.xml"
    NEUTRAL = "ooo"
    #: layout origin x, y; hand start x, y, z (drawn from the seed only, never from θ)
    LAYOUT_LOW = (-0.03, 0.74, -0.10, 0.52, 0.22)
    LAYOUT_HIGH = (0.03, 0.78, 0.10, 0.58, 0.30)
    HAND_INIT = (0.0, 0.55, 0.25)
    SEGMENT = {"object": tuple(f"f{k}_faucet_link2" for k in range(N_FAUCETS)), "wrist": ("right_l6", "right_hand")}
    CAMERA_POS = (0.0, 1.35, 0.70)
    CAMERA_TARGET = (0.0, 0.78, 0.12)
    CAMERA_FOVY = 65.0
    SUCCESS_RADIUS = 0.07
    HANDLE_Z = 0.125

    def __init__(self, image_size: int = 128, max_steps: int = 1200, background: str = "plain",
                 appearance: str = "default"):
        self.XML_VARS = {"FAUCETS": faucet_bodies()}
        super().__init__(image_size=image_size, max_steps=max_steps, background=background, appearance=appearance)
        self._hinges = [self.joint_id(f"f{k}_knob_Joint_1") for k in range(N_FAUCETS)]
        for j in self._hinges:
            self.model.jnt_solimp[j] = LIMIT_SOLIMP
            self.model.jnt_solref[j] = LIMIT_SOLREF
        self.bases = np.zeros((N_FAUCETS, 3))

    def _place_objects(self, layout: np.ndarray) -> None:
        for k, (dx, dy) in enumerate(OFFSETS):
            self.bases[k] = (layout[0] + dx, layout[1] + dy, 0.0)
            self.model.body_pos[self.body_id(f"f{k}_base")] = self.bases[k]
            self.data.qpos[self.model.jnt_qposadr[self._hinges[k]]] = 0.0
        self.hand_init_pos = np.array(layout[2:5], dtype=float)

    def _apply_hidden(self, theta: str) -> None:
        for j, letter in zip(self._hinges, theta):
            self.model.jnt_range[j] = RANGES[LETTERS[letter]]

    def tip(self, k: int) -> np.ndarray:
        link = self.data.body(f"f{k}_faucet_link2")
        return link.xpos + link.xmat.reshape(3, 3) @ np.array([0.0, -HANDLE_LENGTH, 0.001])

    def _visible_objects(self) -> dict[str, np.ndarray]:
        links = [self.data.body(f"f{k}_faucet_link2") for k in range(N_FAUCETS)]
        return {"pos": np.stack([lk.xpos for lk in links]), "quat": np.stack([lk.xquat for lk in links]),
                "tip": np.stack([self.tip(k) for k in range(N_FAUCETS)])}

    # metaworld's observation has room for two objects: it holds the first two faucets (nothing reads it)
    def _get_pos_objects(self) -> np.ndarray:
        return self._visible_objects()["pos"][:2].ravel()

    def _get_quat_objects(self) -> np.ndarray:
        return self._visible_objects()["quat"][:2].ravel()

    def target(self, k: int) -> np.ndarray:
        sign = 1.0 if self.hidden[k] == "o" else -1.0
        return self.bases[k] + np.array([sign * HANDLE_LENGTH, 0.0, self.HANDLE_Z])

    def turned(self) -> list[bool]:
        """Per faucet: its tip within the success radius of its direction's target."""
        return [bool(np.linalg.norm(self.tip(k) - self.target(k)) <= self.SUCCESS_RADIUS) for k in range(N_FAUCETS)]

    def _update_success(self) -> bool:
        return all(self.turned())


class _One:
    """What :class:`TurnFaucetPolicy` needs from an env, for one of the three faucets."""

    def __init__(self, env: TurnFaucetsEnv, k: int):
        self.env, self.k = env, k

    def visible_state(self) -> dict[str, np.ndarray]:
        s = self.env.visible_state()
        return {"hand": s["hand"], "pos": s["pos"][self.k], "quat": s["quat"][self.k]}


class TurnFaucetsPolicy:
    """Turn the faucets left to right with the guessed letters; stop at the first jam (module docstring).

    A faucet is done when its handle has turned ``DONE`` rad the guessed way; it jammed when, ``PATIENCE``
    steps into pushing, it has turned less than ``MOVED`` rad. Between faucets the hand rises ``LIFT``
    above the handles before moving on.
    """

    DONE = 1.25  # rad (success needs ≳ 1.17: the tip within 7 cm of the target at 1.57)
    MOVED = 0.15  # rad
    PATIENCE = 60  # steps of pushing
    LIFT = 0.12  # m above the handle axis

    def __init__(self, guess: str):
        if not (isinstance(guess, str) and len(guess) == N_FAUCETS and set(guess) <= set(LETTERS)):
            raise ValueError(f"guess must be three letters o / c (one per faucet, left to right), got {guess!r}")
        self.guess = guess
        self.k = 0
        self.sub = TurnFaucetPolicy(LETTERS[guess[0]])
        self.pushing = 0
        self.rising = False  # after a faucet: up to the travel height before moving on
        self.jammed = False
        self.hold: np.ndarray | None = None

    def __call__(self, env: TurnFaucetsEnv) -> np.ndarray:
        hand = env.hand_pos()
        travel_z = env.bases[0][2] + env.HANDLE_Z + self.LIFT
        if self.jammed or self.k >= N_FAUCETS:
            if self.hold is None:
                self.hold = np.array([hand[0], hand[1], travel_z])  # back off above the handles and hold
            return np.array([*move_towards(hand, self.hold, 10.0), 1.0])
        if self.rising:
            if hand[2] < travel_z - 0.01:
                return np.array([*move_towards(hand, np.array([hand[0], hand[1], travel_z]), 10.0), 1.0])
            self.rising = False
        one = _One(env, self.k)
        phi = handle_angle(one.visible_state()["quat"])
        if self.sub.phase == 2:
            self.pushing += 1
            if self.sub.sign * phi >= self.DONE:
                self.k, self.pushing, self.rising = self.k + 1, 0, True
                if self.k < N_FAUCETS:
                    self.sub = TurnFaucetPolicy(LETTERS[self.guess[self.k]])
                return self(env)
            if self.pushing >= self.PATIENCE and self.sub.sign * phi < self.MOVED:
                self.jammed = True
                return self(env)
        return self.sub(one)
