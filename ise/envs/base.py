"""The shared Sawyer base of the suite: model building, hidden parameter, rendering, success.

Only ``ise.envs`` touches MuJoCo and Meta-World. Quirks handled here, once:

- metaworld's ``SawyerXYZEnv`` builds its model from ``model_name``, a path that must exist. Our task
  XML files live in ``ise/envs/xml/`` and include metaworld's robot, table and object assets by
  absolute path; the asset directory is substituted in memory and the model is compiled from the
  string, so nothing is ever written to disk at run time (the reference code raced on one XML file).
- MuJoCo resolves the *textures and meshes* named inside included files relative to the top-level
  file, so the XML sets ``meshdir``/``texturedir`` to metaworld's ``assets/sawyer_xyz`` (the folder
  metaworld's own task files sit in).
- ``reset(seed)`` of metaworld ignores the seed and draws object positions from global ``np.random``.
  We draw the layout from ``np.random.default_rng(seed)`` instead, and θ from an independent child
  stream, so the same seed gives the same scene for every θ.
- The hidden parameter θ is applied by writing model fields (inertial offset, friction, joint limits)
  *after* the scene has been reset and settled with a fixed neutral θ: the first frame is then
  byte-identical for every θ, and θ acts from the first step on.
- All sites are hidden in renders (metaworld's fingertip sites are red dots), and so are geom groups
  3–5, where invisible collision geoms live.
- ``background`` (other than ``plain``) repaints the table's and the floor's textures per scene, from a
  third stream of the seed (layout and θ keep theirs): visual only, so the dynamics and the layout are
  those of the plain scene, and θ stays invisible. The textures live in ``model.tex_data``; a renderer
  that already exists gets them re-uploaded (``mjr_uploadTexture``). ``appearance: randomized`` likewise
  recolours the task object (its visible geoms' ``geom_rgba``, material dropped) from a fourth stream.
"""

from __future__ import annotations

import colorsys
import logging
import os
from pathlib import Path
from typing import Any, ClassVar

import mujoco
import numpy as np
from gymnasium.spaces import Box
from metaworld.sawyer_xyz_env import SawyerXYZEnv

from ise.constants import APPEARANCES, BACKGROUNDS
from ise.envs.render import FastRenderer, camera_matrix, look_at_xyaxes
from ise.envs.spec import TaskSpec, get_spec

log = logging.getLogger(__name__)

XML_DIR = Path(__file__).parent / "xml"
CAMERA = "ise_cam"
BACKGROUND_TEXTURES = ("T_table", "T_floor")
"""The textures a ``background`` other than plain repaints (:data:`ise.constants.BACKGROUNDS`)."""


def metaworld_assets() -> str:
    import metaworld

    return os.path.join(os.path.dirname(metaworld.__file__), "assets")


def move_towards(cur: np.ndarray, target: np.ndarray, gain: float) -> np.ndarray:
    """The scripted policies' proportional hand command: ``gain·(target − cur)``, clipped to the action box [−1, 1]."""
    return np.clip(gain * (np.asarray(target) - np.asarray(cur)), -1.0, 1.0)


class SysIdEnv(SawyerXYZEnv):
    """Base class of the five tasks. Subclasses set the class attributes and the hooks below.

    Hooks: ``_place_objects`` (write the layout into qpos/model before the hand settles),
    ``_apply_hidden`` (write θ into the model), ``_visible_objects`` (what a policy may see),
    ``_update_success`` (per-step success, may latch).
    """

    TASK: ClassVar[str]
    XML: ClassVar[str]
    HAND_LOW: ClassVar[tuple[float, float, float]] = (-0.5, 0.40, 0.05)
    HAND_HIGH: ClassVar[tuple[float, float, float]] = (0.5, 1.0, 0.5)
    HAND_INIT: ClassVar[tuple[float, float, float]] = (0.0, 0.6, 0.2)
    LAYOUT_LOW: ClassVar[tuple[float, ...]] = (0.0,)
    LAYOUT_HIGH: ClassVar[tuple[float, ...]] = (0.0,)
    NEUTRAL: ClassVar[Any]
    CAMERA_POS: ClassVar[tuple[float, float, float]]
    CAMERA_TARGET: ClassVar[tuple[float, float, float]]
    CAMERA_FOVY: ClassVar[float] = 45.0
    #: extra ``{NAME}`` substitutions in the XML template
    XML_VARS: ClassVar[dict[str, str]] = {}
    #: segmentation targets: name -> bodies whose subtrees form the mask
    SEGMENT: ClassVar[dict[str, tuple[str, ...]]] = {"wrist": ("right_l6", "right_hand")}
    metadata = {"render_modes": ["rgb_array"], "render_fps": 80}

    def __init__(self, image_size: int = 128, max_steps: int = 500, background: str = "plain",
                 appearance: str = "default"):
        if background not in BACKGROUNDS:
            raise ValueError(f"unknown background {background!r}: choose one of {list(BACKGROUNDS)}")
        if appearance not in APPEARANCES:
            raise ValueError(f"unknown appearance {appearance!r}: choose one of {list(APPEARANCES)}")
        self.appearance = appearance
        self.task_spec: TaskSpec = get_spec(self.TASK)
        self.image_size = int(image_size)
        self.background = background
        super().__init__(
            hand_low=self.HAND_LOW,
            hand_high=self.HAND_HIGH,
            width=self.image_size,
            height=self.image_size,
        )
        self.max_path_length = int(max_steps)
        self._set_task_called = True  # we never use metaworld's Task objects (see reset)
        self._partially_observable = True  # the goal slot of obs stays zero: no θ leaks through it
        self._freeze_rand_vec = True
        self.hand_init_pos = np.array(self.HAND_INIT, dtype=float)
        self.init_config = {"hand_init_pos": self.hand_init_pos}
        self._random_reset_space = Box(np.array(self.LAYOUT_LOW), np.array(self.LAYOUT_HIGH), dtype=np.float64)
        self.goal_space = Box(np.array(self.HAND_LOW), np.array(self.HAND_HIGH), dtype=np.float64)
        self._last_rand_vec = np.array(self.LAYOUT_LOW, dtype=float)
        self._target_pos = np.zeros(3)  # metaworld's goal slot; zeroed in obs (partially observable)
        self._renderer: FastRenderer | None = None  # created on first use: sweeps never render
        self._painted = False  # whether the background textures were ever repainted
        self._textures = {name: self._texture_slice(name) for name in BACKGROUND_TEXTURES}
        self._plain_textures = {name: self.model.tex_data[sl].copy() for name, sl in self._textures.items()}
        obj = self.SEGMENT.get("object")
        geoms = self.subtree_geoms(obj) if obj else np.zeros(0, dtype=np.int32)
        self._object_geoms = geoms[self.model.geom_group[geoms] <= 2]  # the rendered ones (groups 0-2)
        self._default_look = (self.model.geom_rgba[self._object_geoms].copy(), self.model.geom_matid[self._object_geoms].copy())
        self.hidden: Any = None
        self.seed_value: int | None = None
        self.success = False

    # ----------------------------------------------------------------------------- model building
    @property
    def model_name(self) -> str:
        return str(XML_DIR / self.XML)

    def _camera_xml(self) -> str:
        xyaxes = look_at_xyaxes(self.CAMERA_POS, self.CAMERA_TARGET)
        pos = " ".join(f"{v:.6f}" for v in self.CAMERA_POS)
        return f'<camera name="{CAMERA}" mode="fixed" pos="{pos}" xyaxes="{xyaxes}" fovy="{self.CAMERA_FOVY}"/>'

    def _xml_string(self) -> str:
        text = Path(self.model_name).read_text()
        subs = {"MW": metaworld_assets(), "CAMERA": self._camera_xml(), **self.XML_VARS}
        for key, value in subs.items():
            text = text.replace("{" + key + "}", str(value))
        return text

    def _initialize_simulation(self) -> tuple[mujoco.MjModel, mujoco.MjData]:
        model = mujoco.MjModel.from_xml_string(self._xml_string())
        model.vis.quality.offsamples = 0  # must be set before any renderer exists (design §3)
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, self.width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, self.height)
        return model, mujoco.MjData(model)

    # ----------------------------------------------------------------------------- name lookups
    def body_id(self, name: str) -> int:
        i = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, name)
        if i < 0:
            raise KeyError(f"body {name!r} is not in the {self.TASK} model")
        return i

    def geom_id(self, name: str) -> int:
        i = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, name)
        if i < 0:
            raise KeyError(f"geom {name!r} is not in the {self.TASK} model")
        return i

    def joint_id(self, name: str) -> int:
        i = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if i < 0:
            raise KeyError(f"joint {name!r} is not in the {self.TASK} model")
        return i

    def subtree_geoms(self, bodies: tuple[str, ...]) -> np.ndarray:
        """Geom ids of every geom under the named bodies (their whole subtrees)."""
        roots = {self.body_id(b) for b in bodies}
        keep = []
        for g in range(self.model.ngeom):
            b = int(self.model.geom_bodyid[g])
            while b != 0 and b not in roots:
                b = int(self.model.body_parentid[b])
            if b in roots:
                keep.append(g)
        return np.array(keep, dtype=np.int32)

    # ----------------------------------------------------------------------------- episode
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Reset to the scene of ``seed`` with hidden parameter ``options["hidden"]``.

        Without ``hidden``, θ is drawn from the task's evaluation distribution (from a stream
        independent of the layout's). Returns ``(obs, info)``; obs never contains θ.
        """
        options = dict(options or {})
        unknown = set(options) - {"hidden"}
        if unknown:
            raise ValueError(f"unknown reset options {sorted(unknown)}: the only option is 'hidden'")
        # children 0 and 1 are the same whatever the count: the background's and appearance's streams
        # (2 and 3) leave layout and θ as they were
        layout_ss, hidden_ss, background_ss, appearance_ss = np.random.SeedSequence(seed).spawn(4)
        layout_rng = np.random.default_rng(layout_ss)
        theta = options.get("hidden")
        theta = self.task_spec.sample_eval(np.random.default_rng(hidden_ss)) if theta is None else theta
        theta = self.task_spec.check_hidden(theta)

        self.seed_value = seed
        self._last_rand_vec = layout_rng.uniform(self._random_reset_space.low, self._random_reset_space.high)
        self.curr_path_length = 0
        self.success = False
        mujoco.mj_resetData(self.model, self.data)
        self._apply_hidden(self.NEUTRAL)
        self._place_objects(self._last_rand_vec)
        mujoco.mj_forward(self.model, self.data)
        self._reset_hand()
        self._settle()
        self._apply_hidden(theta)
        self.hidden = theta
        self._paint_background(np.random.default_rng(background_ss))
        self._paint_object(np.random.default_rng(appearance_ss))
        mujoco.mj_forward(self.model, self.data)
        obs = self._get_obs()
        self._prev_obs = obs[:18].copy()
        obs[18:36] = self._prev_obs
        return obs.astype(np.float64), {"hidden": theta, "seed": seed}

    def reset_model(self) -> np.ndarray:  # metaworld's hook; our reset does the work
        return self._get_obs()

    def _settle(self) -> None:
        """Zero all velocities after the hand has settled, so every episode starts at rest."""
        self.data.qvel[:] = 0.0
        self.data.qacc_warmstart[:] = 0.0

    def advance(self, action: np.ndarray) -> bool:
        """One control step of metaworld's :meth:`step` without its observation and reward; returns success.

        The same physics, in the same order: the mocap moves by the clipped action, the gripper gets
        ``±action[3]``, ``frame_skip`` substeps run, then the kinematics are recomputed and the success
        updated. What is skipped (``_get_obs``, its clip, ``_prev_obs``) writes nothing the simulation
        reads, so a rollout of ``advance`` is state-for-state the one of ``step``
        (``tests/envs/test_advance.py``). A rollout reads only the success, and building the observation
        took about a third of its time (``benchmarks/envs.py``: ``ms_per_step`` against ``ms_per_advance``).
        """
        if len(action) != 4:
            raise ValueError(f"actions have 4 entries (dx, dy, dz, grip), got {len(action)}")
        self.set_xyz_action(action[:3])
        if self.curr_path_length >= self.max_path_length:
            raise ValueError("You must reset the env manually once truncate==True")
        self.do_simulation([action[-1], -action[-1]], n_frames=self.frame_skip)
        self.curr_path_length += 1
        for site in self._target_site_config:
            self._set_pos_site(*site)
        if self._did_see_sim_exception:  # metaworld's step: an unstable simulation never succeeds
            return False
        mujoco.mj_forward(self.model, self.data)
        if not self.success:
            self.success = bool(self._update_success())
        return self.success

    def evaluate_state(self, obs: np.ndarray, action: np.ndarray) -> tuple[float, dict[str, Any]]:
        if not self.success:
            self.success = bool(self._update_success())
        return float(self.success), {"success": float(self.success)}

    @property
    def _target_site_config(self) -> list:
        return []  # no goal sites: nothing θ-dependent is ever drawn

    def _get_pos_objects(self) -> np.ndarray:
        return np.asarray(self._visible_objects()["pos"], dtype=float).ravel()

    def _get_quat_objects(self) -> np.ndarray:
        return np.asarray(self._visible_objects()["quat"], dtype=float).ravel()

    # ----------------------------------------------------------------------------- background
    def _texture_slice(self, name: str) -> slice:
        i = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_TEXTURE, name)
        if i < 0:
            raise KeyError(f"texture {name!r} is not in the {self.TASK} model")
        adr = int(self.model.tex_adr[i])
        size = int(self.model.tex_width[i]) * int(self.model.tex_height[i]) * int(self.model.tex_nchannel[i])
        return slice(adr, adr + size)

    def _paint_background(self, rng: np.random.Generator) -> None:
        """Write this scene's table and floor textures (:data:`ise.constants.BACKGROUNDS`); plain restores metaworld's."""
        if self.background == "plain" and not self._painted:
            return  # nothing was ever repainted: leave the model untouched
        for name, sl in self._textures.items():
            i = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_TEXTURE, name)
            nch = int(self.model.tex_nchannel[i])
            n = (sl.stop - sl.start) // nch
            if self.background == "plain":
                texels = self._plain_textures[name]
            elif self.background == "pixel_noise":
                texels = rng.integers(0, 256, size=(n, nch), dtype=np.uint8).ravel()
            else:
                texels = np.tile(rng.integers(0, 256, size=nch, dtype=np.uint8), n)
            self.model.tex_data[sl] = texels
            if self._renderer is not None:
                self._renderer.upload_texture(i)
        self._painted = self.background != "plain"

    def _paint_object(self, rng: np.random.Generator) -> None:
        """``randomized``: the task object's visible geoms take one colour of this scene, without material."""
        rgba, matid = self._default_look
        if self.appearance == "default":
            self.model.geom_rgba[self._object_geoms] = rgba
            self.model.geom_matid[self._object_geoms] = matid
            return
        h, sat, val = rng.uniform(0.0, 1.0), rng.uniform(0.5, 1.0), rng.uniform(0.35, 1.0)
        self.model.geom_rgba[self._object_geoms] = (*colorsys.hsv_to_rgb(h, sat, val), 1.0)
        self.model.geom_matid[self._object_geoms] = -1

    # ----------------------------------------------------------------------------- hooks
    def _place_objects(self, layout: np.ndarray) -> None:
        raise NotImplementedError

    def _apply_hidden(self, theta: Any) -> None:
        raise NotImplementedError

    def _visible_objects(self) -> dict[str, np.ndarray]:
        raise NotImplementedError

    def _update_success(self) -> bool:
        raise NotImplementedError

    # ----------------------------------------------------------------------------- state for policies
    def hand_pos(self) -> np.ndarray:
        """Tool-centre point (between the fingertips), world frame (m)."""
        return np.asarray(self.tcp_center, dtype=float).copy()

    def visible_state(self) -> dict[str, np.ndarray]:
        """What a scripted policy may read: the hand and the objects' *visible* poses, never θ."""
        state = {k: np.array(v, dtype=float) for k, v in self._visible_objects().items()}
        state["hand"] = self.hand_pos()
        return state

    # ----------------------------------------------------------------------------- rendering
    @property
    def renderer(self) -> FastRenderer:
        if self._renderer is None:
            self._renderer = FastRenderer(self.model, self.image_size, CAMERA)
        return self._renderer

    def render(self) -> np.ndarray:
        """Upright (H, W, 3) uint8 RGB from the task camera."""
        return self.renderer.rgb(self.data)

    def render_depth(self) -> np.ndarray:
        """(H, W) float32 metric depth (m) along the task camera's optical axis."""
        return self.renderer.depth(self.data)

    def render_segmentation(self, target: str = "object") -> np.ndarray:
        """(H, W) bool mask of the bodies named by ``SEGMENT[target]`` (e.g. ``object``, ``wrist``)."""
        if target not in self.SEGMENT:
            raise ValueError(f"unknown segmentation target {target!r} for {self.TASK}: choose one of {list(self.SEGMENT)}")
        ids = self.renderer.segmentation(self.data)
        return np.isin(ids, self.subtree_geoms(self.SEGMENT[target]))

    def camera_matrix(self) -> np.ndarray:
        """3×4 projection matrix of the render camera (see :func:`ise.envs.render.camera_matrix`)."""
        return camera_matrix(self.model, self.data, CAMERA, self.image_size)

    def observe(self, target: str = "object") -> dict[str, np.ndarray]:
        """First-frame inputs of the action module: rgb, depth, mask of ``target``, camera matrix."""
        return {
            "rgb": self.render(),
            "depth": self.render_depth(),
            "mask": self.render_segmentation(target),
            "cmat": self.camera_matrix(),
        }

    def close(self) -> None:
        # Close the GL context explicitly: left to interpreter exit, EGL teardown prints tracebacks.
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        super().close()
