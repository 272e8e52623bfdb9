"""View-frustum test of axis-aligned boxes, for culling static scene pieces before rendering.

Used by :class:`mjav.sensors.depth_scene.DepthScene` when its mesh is tiled. Measured on llvmpipe
(128², generator-v2 scenes): out-of-view triangles cost little (all 12k behind the camera: ~0.2 ms
above an empty frame) next to each draw call (~7 us per geom), so tiling and culling gained nothing
over a single mesh; kept for cameras whose geoms cannot be merged (e.g. a colour camera).
"""
from __future__ import annotations

import numpy as np


def boxes_outside_frustum(centres: np.ndarray, halves: np.ndarray, cam_pos: np.ndarray, cam_mat: np.ndarray,
                          fovy_deg: float, aspect: float = 1.0, zfar: float = np.inf,
                          margin: float = 1e-3) -> np.ndarray:
    """Boolean (N,): True for boxes lying entirely outside a perspective camera's view frustum.

    ``cam_pos`` and ``cam_mat`` (3x3 or flat 9, columns right, up, backward: MuJoCo's camera
    frame, as in ``data.cam_xpos``/``cam_xmat``) give the pose; ``fovy_deg`` the vertical field of
    view, ``aspect`` width / height. Conservative: a box is culled only when it lies wholly behind
    one of the four side planes or the far plane (grown by ``margin`` metres); the near plane is not
    tested, so a box holding the camera is always kept, as is any box the frustum touches.
    """
    r = np.asarray(cam_mat, np.float64).reshape(3, 3)
    right, up, forward = r[:, 0], r[:, 1], -r[:, 2]
    ty = np.tan(np.radians(fovy_deg) / 2)
    tx = ty * aspect
    # inward plane normals through the camera: inside when n . (p - cam) >= 0
    normals = np.stack([tx * forward - right, tx * forward + right, ty * forward - up, ty * forward + up])
    offsets = np.zeros(4)
    if np.isfinite(zfar):
        normals = np.vstack([normals, -forward])
        offsets = np.append(offsets, zfar)
    dist = (centres - cam_pos) @ normals.T + offsets  # signed distance of the centre, scaled by |n|
    reach = np.abs(halves) @ np.abs(normals).T + margin * np.linalg.norm(normals, axis=1)
    return (dist + reach < 0).any(axis=1)
