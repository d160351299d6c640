"""Fast headless rendering of RGB, metric depth and body segmentation, plus the camera matrix.

design §3's recipe: ``model.vis.quality.offsamples = 0`` before any renderer exists (multisampling is
the main cost of llvmpipe), and shadows and reflections switched off in ``scene.flags`` after every
``update_scene`` (``update_scene`` resets them from the model). That is ~10× cheaper than MuJoCo's
defaults on a CPU rasteriser.

Our task cameras are defined upright (``xyaxes`` with the image-up axis pointing up), so no flip is
needed. Metaworld's ``corner*`` cameras have their up axis pointing down; for those the image must be
rotated 180° (``img[::-1, ::-1]``), which :class:`FastRenderer` does when ``flip=True``.
"""

from __future__ import annotations

import mujoco
import numpy as np


def look_at_xyaxes(pos, target, up=(0.0, 0.0, 1.0)) -> str:
    """MJCF ``xyaxes`` for a camera at ``pos`` looking at ``target`` with image-up along ``up``.

    MuJoCo cameras look along their −z axis, with +x to the image right and +y to the image top.
    """
    pos, target, up = (np.asarray(v, dtype=float) for v in (pos, target, up))
    forward = target - pos
    forward /= np.linalg.norm(forward)
    x = np.cross(forward, up)
    x /= np.linalg.norm(x)
    y = np.cross(x, forward)
    return " ".join(f"{v:.6f}" for v in (*x, *y))


def camera_matrix(
    model: mujoco.MjModel, data: mujoco.MjData, camera: str, size: int, flip: bool = False
) -> np.ndarray:
    """3×4 projection P with ``[u·w, v·w, w] = P @ [X, 1]`` for an upright ``size``×``size`` image.

    u grows to the right and v downwards, in pixel-index units (pixel centres at integers), and w is
    the positive metric depth along the optical axis, i.e. exactly what :meth:`FastRenderer.depth`
    returns at that pixel.

    Symbols: f = (H/2)/tan(fovy/2); (c_u, c_v) = ((W−1)/2, (H−1)/2); R rows are the camera's x, y, z
    axes in world coordinates (``cam_xmat`` columns), c its position.
    """
    cam_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
    if cam_id < 0:
        raise ValueError(f"camera {camera!r} is not in the model")
    fovy = np.deg2rad(model.cam_fovy[cam_id])
    f = (size / 2) / np.tan(fovy / 2)
    c = (size - 1) / 2
    rot = data.cam_xmat[cam_id].reshape(3, 3).T  # rows: camera x, y, z axes in world frame
    pos = data.cam_xpos[cam_id]
    x, y, z = np.hstack([rot, -rot @ pos[:, None]])  # rows of the extrinsic [R | −R c]
    w = -z  # camera looks along −z: positive depth
    proj = np.stack([f * x + c * w, -f * y + c * w, w])
    if flip:  # a 180° image rotation maps (u, v) to (W−1−u, H−1−v)
        proj = np.array([[-1.0, 0.0, size - 1.0], [0.0, -1.0, size - 1.0], [0.0, 0.0, 1.0]]) @ proj
    return proj


class FastRenderer:
    """One offscreen renderer per env, reused for RGB, depth and segmentation.

    Args:
        model: the compiled model; ``vis.quality.offsamples`` must already be 0 (set at compile time).
        size: image height and width in pixels.
        camera: camera name.
        flip: rotate the image 180° (for metaworld's upside-down ``corner*`` cameras).
    """

    def __init__(self, model: mujoco.MjModel, size: int, camera: str, flip: bool = False):
        self.model = model
        self.size = size
        self.camera = camera
        self.flip = flip
        self._renderer = mujoco.Renderer(model, size, size)
        self.scene_option = mujoco.MjvOption()  # geom groups 0–2 visible (3–5 hold invisible geoms)
        self.scene_option.sitegroup[:] = 0  # no sites: metaworld's fingertip sites are red dots

    def _update(self, data: mujoco.MjData) -> None:
        self._renderer.update_scene(data, camera=self.camera, scene_option=self.scene_option)
        flags = self._renderer.scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0

    def _out(self, img: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(img[::-1, ::-1]) if self.flip else img

    def rgb(self, data: mujoco.MjData) -> np.ndarray:
        """(H, W, 3) uint8, upright."""
        self._update(data)
        return self._out(self._renderer.render())

    def depth(self, data: mujoco.MjData) -> np.ndarray:
        """(H, W) float32 metric depth along the optical axis (m), upright."""
        self._renderer.enable_depth_rendering()
        try:
            self._update(data)
            return self._out(self._renderer.render().astype(np.float32))
        finally:
            self._renderer.disable_depth_rendering()

    def segmentation(self, data: mujoco.MjData) -> np.ndarray:
        """(H, W) int32 geom id per pixel (−1 where no geom is visible), upright."""
        self._renderer.enable_segmentation_rendering()
        try:
            self._update(data)
            seg = self._renderer.render()
        finally:
            self._renderer.disable_segmentation_rendering()
        ids = np.where(seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM), seg[..., 0], -1).astype(np.int32)
        return self._out(ids)

    def upload_texture(self, texture_id: int) -> None:
        """Send the model's (changed) texture ``texture_id`` to this renderer's GL context (made current
        first: with several envs in one process, another env's context may be the current one)."""
        if self._renderer._gl_context is not None:
            self._renderer._gl_context.make_current()
        mujoco.mjr_uploadTexture(self.model, self._renderer._mjr_context, texture_id)

    def close(self) -> None:
        self._renderer.close()
