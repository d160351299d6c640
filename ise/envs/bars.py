"""Push bar and pick bar: the hidden parameter is the bar's centre-of-mass offset (design §3).

The bar is a point mass (explicit inertial, tiny isotropic inertia ~8.8e-4) carried by a massless
0.40 × 0.04 × 0.04 m rod. θ is the reference code's ``cm_offset``: the COM sits at ``−0.9·θ`` from the
rod's visible centre, along the rod. The guess is the contact (push) or grasp point's offset from the
visible centre, so the correct guess is ``−0.9·θ``. A policy sees the rod's pose, never the COM.
"""

from __future__ import annotations

import numpy as np

from ise.envs.base import SysIdEnv, move_towards
from ise.envs.spec import COM_SCALE


def com_offset(theta: float) -> float:
    """Signed x offset (m) of the hidden COM from the rod's visible centre."""
    return COM_SCALE * float(theta)


class _BarEnv(SysIdEnv):
    XML = "bar.xml"
    NEUTRAL = 0.0
    HAND_LOW = (-0.5, 0.40, -0.05)  # low enough for the fingertips to reach the rod's lower half
    SEGMENT = {"object": ("bar",), "wrist": ("right_l6", "right_hand")}
    CAMERA_POS = (0.0, 1.30, 0.55)  # across the table, facing the robot: the arm never hides the bar
    CAMERA_TARGET = (0.0, 0.70, 0.03)
    CAMERA_FOVY = 45.0

    def _place_objects(self, layout: np.ndarray) -> None:
        x, y = layout[0], layout[1]
        qadr = self.model.jnt_qposadr[self.joint_id("bar_joint")]
        self.data.qpos[qadr : qadr + 7] = [x, y, 0.02, 1.0, 0.0, 0.0, 0.0]

    def _apply_hidden(self, theta: float) -> None:
        # The inertial frame is the COM: moving it moves the mass, not the rod (design §A1.1).
        self.model.body_ipos[self.body_id("bar")] = [com_offset(theta), 0.0, 0.0]

    def _visible_objects(self) -> dict[str, np.ndarray]:
        bar = self.data.body("bar")
        return {"pos": bar.xpos.copy(), "quat": bar.xquat.copy(), "axis": bar.xmat.reshape(3, 3)[:, 0].copy()}

    def com(self) -> np.ndarray:
        """World position of the hidden COM (for success and tests only; policies never call it)."""
        return self.data.body("bar").xipos.copy()


class PushBarEnv(_BarEnv):
    """Push the bar so that its COM ends within 5 cm of the green goal disk."""

    TASK = "push_bar"
    XML_VARS = {"MASS": "5.0", "FRICTION": "1.0", "GOAL_GROUP": "1"}
    # bar centre x, y (design §A1.1); goal x relative to the bar's visible centre. The reference drew
    # the goal x independently in [-0.1, 0.1]; with the hidden COM up to 0.16 m off-centre that asks for
    # pushes up to 55° off the pusher's face normal, which no pusher executes reliably.
    LAYOUT_LOW = (-0.1, 0.60, -0.05)
    LAYOUT_HIGH = (0.1, 0.70, 0.05)
    GOAL_Y = 0.88
    SUCCESS_RADIUS = 0.05
    goal = np.array([0.0, GOAL_Y, 0.02])

    def _place_objects(self, layout: np.ndarray) -> None:
        super()._place_objects(layout)
        self.goal = np.array([layout[0] + layout[2], self.GOAL_Y, 0.02])
        self.model.body_pos[self.body_id("goal")] = [self.goal[0], self.GOAL_Y, 0.0]

    def _visible_objects(self) -> dict[str, np.ndarray]:
        state = super()._visible_objects()
        state["goal"] = self.goal.copy()
        return state

    def _update_success(self) -> bool:
        return bool(np.linalg.norm(self.com() - self.goal) <= self.SUCCESS_RADIUS)


class PickBarEnv(_BarEnv):
    """Grasp the heavy bar and lift it: success when the COM rises above 0.18 m."""

    TASK = "pick_bar"
    XML_VARS = {"MASS": "50.0", "FRICTION": "1.0", "GOAL_GROUP": "3"}  # goal disk hidden: no goal
    LAYOUT_LOW = (-0.1, 0.60)
    LAYOUT_HIGH = (0.1, 0.70)
    LIFT_Z = 0.18

    def _update_success(self) -> bool:
        return bool(self.com()[2] > self.LIFT_Z)


class PushBarPolicy:
    """Push at ``guess`` along the rod from its visible centre, towards the goal (design §A2).

    Phases: rise, move above the pre-contact point (7 cm behind the contact point, opposite the push
    direction), descend to mid-bar height, then drive through the contact point towards the goal.
    """

    PUSH_Z = 0.012  # fingertip height: the pads cover the rod's full side
    BACKOFF = 0.07
    LEAD = 0.03  # how far ahead of the hand, along the push line, the target is kept (m)
    SPEED = 0.5  # fraction of the 1 cm/step maximum while pushing

    def __init__(self, guess: float):
        self.guess = float(guess)
        self.phase = 0
        self.contact = None

    def __call__(self, env: SysIdEnv) -> np.ndarray:
        s = env.visible_state()
        hand = s["hand"]
        if self.contact is None:
            self.contact = s["pos"] + self.guess * s["axis"]
            self.goal = s["goal"]
            d = self.goal[:2] - self.contact[:2]
            self.dir = np.array([*(d / np.linalg.norm(d)), 0.0])
            self.start = self.contact - self.BACKOFF * self.dir
        pre = np.array([self.start[0], self.start[1], self.PUSH_Z])
        if self.phase == 0:
            target = np.array([pre[0], pre[1], 0.15])
            if np.linalg.norm(hand[:2] - target[:2]) < 0.01:
                self.phase = 1
        if self.phase == 1:
            target = pre
            if abs(hand[2] - pre[2]) < 0.005:
                self.phase = 2
        if self.phase == 2:
            # Closed loop on the visible pose: keep driving through the guessed contact point, as it
            # moves with the rod, towards the goal. Chasing a fixed point instead lets the hand's lag
            # behind the mocap drift the contact sideways and spin even a correctly pushed bar.
            contact = s["pos"] + self.guess * s["axis"]
            d = self.goal[:2] - contact[:2]
            dist = float(np.linalg.norm(d))
            direction = np.array([*(d / max(dist, 1e-6)), 0.0])
            target = contact + self.LEAD * direction
            target[2] = self.PUSH_Z
            return np.array([*move_towards(hand, target, 10.0) * self.SPEED, 1.0])
        return np.array([*move_towards(hand, target, 10.0), 1.0])


class PickBarPolicy:
    """Grasp the rod at ``guess`` from its visible centre, then lift to 0.25 m (design §A2)."""

    GRASP_Z = 0.008
    LIFT_Z = 0.25

    def __init__(self, guess: float):
        self.guess = float(guess)
        self.phase = 0
        self.grasp = None
        self.closed_steps = 0

    def __call__(self, env: SysIdEnv) -> np.ndarray:
        s = env.visible_state()
        hand = s["hand"]
        if self.grasp is None:
            self.grasp = s["pos"] + self.guess * s["axis"]
        grip = -1.0
        if self.phase == 0:
            target = np.array([self.grasp[0], self.grasp[1], 0.15])
            if np.linalg.norm(hand[:2] - target[:2]) < 0.01:
                self.phase = 1
        if self.phase == 1:
            target = np.array([self.grasp[0], self.grasp[1], self.GRASP_Z])
            if abs(hand[2] - self.GRASP_Z) < 0.01:
                self.phase = 2
        if self.phase == 2:
            target = np.array([self.grasp[0], self.grasp[1], self.GRASP_Z])
            grip = 1.0
            self.closed_steps += 1
            if self.closed_steps > 15:
                self.phase = 3
        if self.phase == 3:
            target = np.array([self.grasp[0], self.grasp[1], self.LIFT_Z])
            grip = 1.0
        return np.array([*move_towards(hand, target, 10.0), grip])
