"""Pixels ↔ 3D with the first frame's metric depth and camera matrix, RANSAC, and rigid fits.

Camera convention (``ise.envs.render.camera_matrix``): P is 3×4 with ``[u·w, v·w, w] = P @ [X, 1]``
for upright images, u to the right, v downwards, pixel centres at integers, and w the positive metric
depth along the optical axis (exactly what ``env.render_depth()`` returns). AVDC's ``get_cmat`` used
negative focal terms and negative depth for mujoco-py's bottom-up buffers (design §B2.4–5, §B5.6);
with this convention neither sign flip is needed.

Symbols: X ∈ R³ world points (m), (u, v) pixels, w depth (m), P the camera matrix, T = (R, t) a rigid
motion applied about a centre c: ``X' = R (X − c) + c + t``.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

__all__ = [
    "RigidFit",
    "apply_rigid",
    "bilinear",
    "facing_plane",
    "fit_rigid_reprojection",
    "kabsch",
    "lift",
    "project",
    "ransac_similarity",
    "ray_plane",
    "rigid_matrix",
]


def _check_cmat(cmat: np.ndarray) -> np.ndarray:
    cmat = np.asarray(cmat, dtype=float)
    if cmat.shape != (3, 4) or not np.all(np.isfinite(cmat)):
        raise ValueError(f"camera matrix must be a finite (3, 4) array, got shape {cmat.shape}")
    return cmat


def lift(uv: np.ndarray, depth: np.ndarray, cmat: np.ndarray) -> np.ndarray:
    """World points of pixels ``uv`` (N, 2) at metric depths ``depth`` (N,): (N, 3).

    Inverts the 3×4 camera matrix extended to 4×4 with the row [0, 0, 0, 1] (AVDC ``to_3d``,
    design §B2.5): ``[X, 1] = P₄⁻¹ [u·w, v·w, w, 1]``.
    """
    cmat = _check_cmat(cmat)
    uv = np.asarray(uv, dtype=float).reshape(-1, 2)
    w = np.asarray(depth, dtype=float).reshape(-1)
    p4 = np.vstack([cmat, [0.0, 0.0, 0.0, 1.0]])
    hom = np.stack([uv[:, 0] * w, uv[:, 1] * w, w, np.ones_like(w)], axis=1)
    return np.linalg.solve(p4, hom.T).T[:, :3]


def project(points: np.ndarray, cmat: np.ndarray) -> np.ndarray:
    """Pixels (N, 2) of world points (N, 3): ``(u, v) = (P X)[:2] / (P X)[2]``."""
    cmat = _check_cmat(cmat)
    x = np.asarray(points, dtype=float).reshape(-1, 3)
    h = x @ cmat[:, :3].T + cmat[:, 3]
    return h[:, :2] / h[:, 2:3]


def ray_plane(uv: np.ndarray, cmat: np.ndarray, point: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """World point (3,) where the viewing ray of pixel ``uv`` meets the plane through ``point`` with
    normal ``normal``. With P = [M | p₄] the camera centre is C = −M⁻¹ p₄ and the ray direction M⁻¹ (u, v, 1)."""
    cmat = _check_cmat(cmat)
    m, p4 = cmat[:, :3], cmat[:, 3]
    centre = -np.linalg.solve(m, p4)
    ray = np.linalg.solve(m, np.array([uv[0], uv[1], 1.0]))
    n = np.asarray(normal, dtype=float)
    den = float(ray @ n)
    if abs(den) < 1e-12:
        raise ValueError("the viewing ray is parallel to the plane")
    return centre + ray * float((np.asarray(point, dtype=float) - centre) @ n) / den


def facing_plane(cmat: np.ndarray) -> np.ndarray:
    """Unit normal (3,) of the vertical planes that face the camera: the optical axis made horizontal."""
    cmat = _check_cmat(cmat)
    n = np.array([cmat[2, 0], cmat[2, 1], 0.0])
    return n / np.linalg.norm(n)


def bilinear(image: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Bilinear lookup of ``image`` (H, W) or (H, W, C) at sub-pixel positions ``uv`` (N, 2), clamped
    to the image border. Returns (N,) or (N, C)."""
    h, w = image.shape[:2]
    u = np.clip(np.asarray(uv[:, 0], dtype=float), 0.0, w - 1.0)
    v = np.clip(np.asarray(uv[:, 1], dtype=float), 0.0, h - 1.0)
    u0 = np.minimum(np.floor(u).astype(int), w - 2) if w > 1 else np.zeros(len(u), int)
    v0 = np.minimum(np.floor(v).astype(int), h - 2) if h > 1 else np.zeros(len(v), int)
    du, dv = u - u0, v - v0
    u1, v1 = np.minimum(u0 + 1, w - 1), np.minimum(v0 + 1, h - 1)
    if image.ndim == 3:
        du, dv = du[:, None], dv[:, None]
    top = image[v0, u0] * (1 - du) + image[v0, u1] * du
    bottom = image[v1, u0] * (1 - du) + image[v1, u1] * du
    return top * (1 - dv) + bottom * dv


# --- RANSAC ----------------------------------------------------------------------------------------


def _similarity_from_pair(p: np.ndarray, q: np.ndarray) -> np.ndarray | None:
    """2D similarity z ↦ a·z + b (complex form) mapping the two points p to the two points q."""
    zp = p[:, 0] + 1j * p[:, 1]
    zq = q[:, 0] + 1j * q[:, 1]
    if abs(zp[1] - zp[0]) < 1e-9:
        return None
    a = (zq[1] - zq[0]) / (zp[1] - zp[0])
    return np.array([a, zq[0] - a * zp[0]])


def ransac_similarity(
    src: np.ndarray, dst: np.ndarray, threshold: float, iters: int = 100, rng: np.random.Generator | None = None
) -> np.ndarray:
    """Inlier mask (N,) of correspondences ``src → dst`` (N, 2) under a 2D similarity (AVDC ``get_transforms``).

    Fischler & Bolles 1981: draw a minimal sample (2 correspondences fix a similarity: scale, rotation,
    translation), count correspondences whose transfer error ``|a·z_src + b − z_dst|`` is below
    ``threshold`` pixels, keep the largest consensus set. design §B2.6: 100 tries, 0.5 px at 480×640
    (AVDC); the threshold scales with resolution and is a parameter here.

    With fewer than 3 correspondences every point is an inlier (nothing to vote with).
    """
    n = len(src)
    if n < 3:
        return np.ones(n, dtype=bool)
    rng = np.random.default_rng(0) if rng is None else rng
    zs = src[:, 0] + 1j * src[:, 1]
    zd = dst[:, 0] + 1j * dst[:, 1]
    best = np.zeros(n, dtype=bool)
    best_count = -1
    for _ in range(int(iters)):
        i, j = rng.choice(n, size=2, replace=False)
        model = _similarity_from_pair(src[[i, j]], dst[[i, j]])
        if model is None:
            continue
        inliers = np.abs(model[0] * zs + model[1] - zd) < threshold
        count = int(inliers.sum())
        if count > best_count:
            best, best_count = inliers, count
    if best_count < 2:  # degenerate: every pair coincident
        return np.ones(n, dtype=bool)
    return best


# --- rigid fits ------------------------------------------------------------------------------------


def rigid_matrix(params: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """4×4 homogeneous matrix of the 6-vector ``(rotvec, t)`` applied about ``centre``:
    ``X' = R (X − c) + c + t``."""
    r = Rotation.from_rotvec(np.asarray(params[:3], dtype=float)).as_matrix()
    c = np.asarray(centre, dtype=float)
    m = np.eye(4)
    m[:3, :3] = r
    m[:3, 3] = c - r @ c + np.asarray(params[3:6], dtype=float)
    return m


def apply_rigid(matrix: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply a 4×4 rigid matrix to points (N, 3) or (3,)."""
    p = np.asarray(points, dtype=float)
    return p @ matrix[:3, :3].T + matrix[:3, 3]


def kabsch(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Least-squares rigid motion (4×4) taking points ``a`` (N, 3) onto ``b`` (N, 3).

    Kabsch 1976 / Umeyama 1991 eq. (39)–(42) without scale: centre both sets, H = Σ (aᵢ − ā)(bᵢ − b̄)ᵀ,
    H = U S Vᵀ, R = V diag(1, 1, det(V Uᵀ)) Uᵀ, t = b̄ − R ā. Needs both sets in 3D, i.e. depth at both
    ends; the plan's later frames have none, which is why :func:`fit_rigid_reprojection` exists.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if a.shape != b.shape or a.ndim != 2 or a.shape[1] != 3 or len(a) < 3:
        raise ValueError(f"kabsch needs two (N ≥ 3, 3) point sets of equal shape, got {a.shape} and {b.shape}")
    ca, cb = a.mean(0), b.mean(0)
    h = (a - ca).T @ (b - cb)
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(vt.T @ u.T)) or 1.0
    r = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    m = np.eye(4)
    m[:3, :3] = r
    m[:3, 3] = cb - r @ ca
    return m


class RigidFit:
    """Result of :func:`fit_rigid_reprojection`.

    Attributes:
        params: the 6-vector (rotation vector (rad), translation (m)) about ``centre``.
        centre: (3,) the rotation centre (the points' centroid).
        matrix: 4×4 world-frame rigid matrix.
        rms_px: root-mean-square reprojection error over the points, in pixels.
    """

    __slots__ = ("params", "centre", "matrix", "rms_px")

    def __init__(self, params: np.ndarray, centre: np.ndarray, rms_px: float):
        self.params = np.asarray(params, dtype=float)
        self.centre = np.asarray(centre, dtype=float)
        self.matrix = rigid_matrix(self.params, self.centre)
        self.rms_px = float(rms_px)


def fit_rigid_reprojection(
    points: np.ndarray,
    uv_next: np.ndarray,
    cmat: np.ndarray,
    x0: np.ndarray | None = None,
    translation_prior: float = 1.0,
    translation_only: bool = False,
) -> RigidFit:
    """6-DoF rigid motion T of 3D points whose projections should land on ``uv_next`` (AVDC ``solve_3d_rigid_tfm``).

    Minimises, over ξ = (ω, t) (rotation vector ω, translation t, applied about the centroid c):

        Σᵢ ‖π(P · T_ξ Xᵢ) − u′ᵢ‖² / N  +  λ² (t · ẑ / 1 m)²

    with π the perspective division, ẑ the camera's optical axis and λ = ``translation_prior`` (pixels
    per metre). design §B2.6: AVDC minimises the same reprojection MSE with the penalty
    max(1, ‖t‖) − 1 by ``scipy.optimize.minimize`` from ξ = 0, and on a loss ≥ 1e-3 px² tries 50
    random restarts in a process pool. Here: a trust-region least-squares solve
    (``scipy.optimize.least_squares``), warm-started from ``x0`` (the previous frame's motion: objects
    move smoothly), with a quadratic prior on the translation *along the optical axis* only: that is
    the direction a small, far patch's projection barely constrains (only through its scale), and the
    prior resolves it towards the least motion without biasing the well-observed motion across the
    image (AVDC's prior acts on all of t). Rotating about the centroid rather than the world origin
    decouples ω from t, so the prior acts on the patch's displacement and not on a rotation's lever arm.

    Args:
        points: (N, 3) world points at the start of the motion.
        uv_next: (N, 2) their observed pixel positions after the motion.
        cmat: (3, 4) camera matrix.
        x0: initial 6-vector (default 0).
        translation_prior: λ above (px per m of motion along the optical axis); 0 disables the prior.
        translation_only: fix ω = 0 (a mocap-driven Sawyer hand never rotates).
    """
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    uv_next = np.asarray(uv_next, dtype=float).reshape(-1, 2)
    cmat = _check_cmat(cmat)
    if len(points) != len(uv_next) or len(points) < 3:
        raise ValueError(f"need ≥ 3 matched points, got {len(points)} 3D and {len(uv_next)} 2D")
    centre = points.mean(0)
    rel = points - centre
    axis = cmat[2, :3] / np.linalg.norm(cmat[2, :3])  # w = axis · X + const: the optical axis
    scale = 1.0 / np.sqrt(len(points))
    x0 = np.zeros(6) if x0 is None else np.asarray(x0, dtype=float).copy()

    if translation_only:
        x0[:3] = 0.0

    def residuals(delta: np.ndarray) -> np.ndarray:
        xi = x0 + (np.concatenate([np.zeros(3), delta]) if translation_only else delta)
        rot = Rotation.from_rotvec(xi[:3]).as_matrix()
        moved = rel @ rot.T + centre + xi[3:]
        err = (project(moved, cmat) - uv_next).ravel() * scale
        return np.concatenate([err, [translation_prior * float(xi[3:] @ axis)]])

    # Solve for the increment from the warm start, not for ξ itself: scipy's trust region starts with
    # radius ‖x0‖ (1 only when x0 = 0), so a warm start near zero would never move.
    sol = least_squares(residuals, np.zeros(3 if translation_only else 6), method="trf", x_scale="jac",
                        max_nfev=200)
    xi = x0 + (np.concatenate([np.zeros(3), sol.x]) if translation_only else sol.x)
    err = (residuals(sol.x)[:-1] / scale).reshape(-1, 2)
    rms = float(np.sqrt(np.mean(np.sum(err**2, axis=1))))
    return RigidFit(xi, centre, rms)
