"""The navigability grid: where the robot's centre can be, and geodesic distances between places.

Occupancy is read from the scene mesh itself, so procedural scenes and imported scans are treated
the same way: floor cells are the footprint of upward-facing triangles at floor height, obstacle
cells the footprint of every triangle clipped to the slab the robot's body sweeps
(``floor + step_height`` to ``floor + robot_height``). Free space is floor minus obstacles; the
navigable set is free space eroded by the robot radius. Geodesic distances use Dijkstra on a
16-connected grid graph (scipy.sparse.csgraph), whose worst-case length error against the true
Euclidean shortest path is ~2.7% (8-connected: ~8%).
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import cv2
import numpy as np
import trimesh
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components, dijkstra

from mjav.cache import cached_arrays, content_hash
from mjav.errors import EpisodeError, SceneFormatError
from mjav.paths import cache_dir
from mjav.scenes.scene import Scene

NAVGRID_VERSION = 1
_SUBPIXEL = 4  # cv2 fixed-point bits when rasterising triangles


@dataclass(frozen=True)
class NavGridParams:
    """What the grid depends on besides the scene."""

    cell: float = 0.05
    robot_radius: float = 0.18
    robot_height: float = 1.5
    step_height: float = 0.05


class NavGrid:
    """Occupancy, navigable mask and geodesic distance fields of one scene on a regular xy grid.

    Cell (i, j) covers x in [origin_x + j*cell, +cell), y in [origin_y + i*cell, +cell).
    """

    def __init__(self, free: np.ndarray, navigable: np.ndarray, origin: np.ndarray, params: NavGridParams,
                 floor_height: float) -> None:
        self.params = params
        self.cell = params.cell
        self.origin = np.asarray(origin, np.float64)
        self.floor_height = float(floor_height)
        # Keep only the largest connected component: islands (inside a wardrobe, outside a window)
        # would give unreachable starts or goals.
        self.navigable = _largest_component(navigable.astype(bool))
        if not self.navigable.any():
            raise EpisodeError("the scene has no navigable floor for a robot of radius "
                               f"{params.robot_radius} m (check floor_height and the mesh's up axis)")
        # Free space the robot can touch: the free component(s) around the navigable set. Pockets
        # enclosed by obstacles (the inside of a wardrobe, whose walls alone are in the slab) are
        # not free; the collision boxes then fill them.
        labels, _ = ndimage.label(free.astype(bool), structure=np.ones((3, 3)))
        touched = np.unique(labels[self.navigable])
        self.free = np.isin(labels, touched[touched > 0])
        self._fields: dict[tuple, np.ndarray] = {}  # by goal cell and by exact goal xy

    # ------------------------------------------------------------------ construction
    @classmethod
    def build(cls, scene: Scene, params: NavGridParams | None = None, use_cache: bool = True) -> "NavGrid":
        """Rasterise the scene into a grid (cached by scene content and parameters)."""
        params = params or NavGridParams()

        def compute() -> dict[str, np.ndarray]:
            free, origin = rasterize_free_space(scene, params)
            dist = cv2.distanceTransform(free.astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
            # distanceTransform measures to the nearest zero pixel centre; a cell is navigable when
            # the robot's disc around its centre stays inside free space.
            navigable = dist * params.cell > params.robot_radius + 0.5 * params.cell
            return {"free": free, "navigable": navigable, "origin": origin}

        if use_cache:
            key = content_hash(scene.digest, vars(params), NAVGRID_VERSION)
            arrays = cached_arrays(cache_dir("navgrid") / f"{key}.npz", compute)
        else:
            arrays = compute()
        return cls(arrays["free"], arrays["navigable"], arrays["origin"], params, scene.floor_height)

    # ------------------------------------------------------------------ coordinates
    @property
    def shape(self) -> tuple[int, int]:
        return self.navigable.shape  # type: ignore[return-value]

    def to_cell(self, xy: np.ndarray) -> np.ndarray:
        """Integer (row, col) of world points (..., 2); may lie outside the grid."""
        xy = np.asarray(xy, np.float64)
        ij = np.floor((xy - self.origin) / self.cell).astype(np.int64)
        return ij[..., ::-1]

    def to_world(self, rc: np.ndarray) -> np.ndarray:
        """World xy of cell centres given (..., 2) (row, col)."""
        rc = np.asarray(rc, np.float64)
        return self.origin + (rc[..., ::-1] + 0.5) * self.cell

    def _inside(self, rc: np.ndarray) -> np.ndarray:
        h, w = self.shape
        return (rc[..., 0] >= 0) & (rc[..., 0] < h) & (rc[..., 1] >= 0) & (rc[..., 1] < w)

    def is_navigable(self, xy: np.ndarray) -> np.ndarray:
        """Whether world points (..., 2) fall in navigable cells."""
        rc = self.to_cell(xy)
        ok = self._inside(rc)
        out = np.zeros(rc.shape[:-1], bool)
        out[ok] = self.navigable[rc[ok][..., 0], rc[ok][..., 1]]
        return out

    def sample_points(self, spacing: float = 0.5) -> np.ndarray:
        """World xy of navigable points on a lattice of ``spacing`` metres (the acoustic receivers)."""
        step = max(1, int(round(spacing / self.cell)))
        h, w = self.shape
        off = step // 2
        rows, cols = np.meshgrid(np.arange(off, h, step), np.arange(off, w, step), indexing="ij")
        rc = np.stack([rows.ravel(), cols.ravel()], -1)
        rc = rc[self.navigable[rc[:, 0], rc[:, 1]]]
        return self.to_world(rc)

    # ------------------------------------------------------------------ geodesics
    @cached_property
    def _graph(self):
        return _grid_graph(self.navigable, self.cell)

    @cached_property
    def _nearest_navigable(self) -> np.ndarray:
        _, idx = ndimage.distance_transform_edt(~self.navigable, return_indices=True)
        return idx  # (2, H, W): row, col of the nearest navigable cell

    def snap(self, xy: np.ndarray) -> np.ndarray:
        """(row, col) of the navigable cell nearest to a world point."""
        rc = np.clip(self.to_cell(xy), 0, np.array(self.shape) - 1)
        return self._nearest_navigable[:, rc[0], rc[1]]

    def distance_field(self, goal_xy: np.ndarray) -> np.ndarray:
        """Geodesic distance (m) from every cell to the goal; inf where unreachable (cached per goal)."""
        exact = (float(goal_xy[0]), float(goal_xy[1]))
        hit = self._fields.get(exact)  # fast path: the same goal every step of an episode
        if hit is not None:
            return hit
        goal_rc = tuple(int(v) for v in self.snap(np.asarray(goal_xy, np.float64)))
        field = self._fields.get(goal_rc)
        if field is None:
            node_of, graph = self._graph
            source = node_of[goal_rc]
            d = dijkstra(graph, directed=False, indices=source)
            field = np.full(self.shape, np.inf)
            field[self.navigable] = d[node_of[self.navigable]]
            if len(self._fields) > 512:
                self._fields.clear()
            self._fields[goal_rc] = field
        self._fields[exact] = field
        return field

    def geodesic_distance(self, xy: np.ndarray, goal_xy: np.ndarray) -> float:
        """Geodesic distance (m) between two world points, continuous in ``xy``.

        The value is the minimum over the navigable cells around ``xy`` of (cell's distance to the
        goal + straight line from ``xy`` to that cell's centre), so it changes smoothly as the robot
        moves. Where the straight segment to the goal stays on navigable cells, the exact
        straight-line distance is returned (no grid-direction error in open view).
        """
        xy = np.asarray(xy, np.float64)
        goal_xy = np.asarray(goal_xy, np.float64)
        if self.line_of_sight(xy, goal_xy):
            return self.euclidean_distance(xy, goal_xy)
        field = self.distance_field(goal_xy)
        goal_rc = self.snap(goal_xy)
        goal_offset = float(np.linalg.norm(self.to_world(goal_rc) - goal_xy))
        rc = self.to_cell(xy)
        h, w = self.shape
        r0, r1 = max(rc[0] - 1, 0), min(rc[0] + 2, h)
        c0, c1 = max(rc[1] - 1, 0), min(rc[1] + 2, w)
        best = np.inf
        if r0 < r1 and c0 < c1:
            window = field[r0:r1, c0:c1]
            rows, cols = np.mgrid[r0:r1, c0:c1]
            centres = self.to_world(np.stack([rows, cols], -1))
            cand = window + np.linalg.norm(centres - xy, axis=-1)
            best = float(np.min(cand))
        if not np.isfinite(best):  # off the navigable set (e.g. pressed against a wall): snap
            near = self.snap(xy)
            best = float(field[near[0], near[1]] + np.linalg.norm(self.to_world(near) - xy))
        return best + goal_offset

    def line_of_sight(self, a: np.ndarray, b: np.ndarray) -> bool:
        """Whether the segment a-b lies on navigable cells (sampled every half cell)."""
        n = int(np.ceil(np.linalg.norm(b - a) / (0.5 * self.cell))) + 1
        t = np.linspace(0.0, 1.0, n)[:, None]
        return bool(self.is_navigable(a + t * (b - a)).all())

    def euclidean_distance(self, xy: np.ndarray, goal_xy: np.ndarray) -> float:
        """Straight-line distance in the floor plane."""
        return float(np.linalg.norm(np.asarray(xy, float) - np.asarray(goal_xy, float)))


def _largest_component(mask: np.ndarray) -> np.ndarray:
    # 4-connectivity, as the geodesic graph: a diagonal move needs both orthogonal cells, so cells
    # touching only at a corner are not connected there either (else their distance would be inf)
    labels, n = ndimage.label(mask)
    if n <= 1:
        return mask
    sizes = np.bincount(labels.ravel())
    sizes[0] = 0
    return labels == int(np.argmax(sizes))


# Offsets (drow, dcol) of a 16-connected neighbourhood, one direction each (the graph is undirected).
_OFFSETS = [(0, 1), (1, 0), (1, 1), (1, -1), (1, 2), (2, 1), (2, -1), (1, -2)]


def _grid_graph(navigable: np.ndarray, cell: float):
    """Sparse undirected graph of navigable cells; moves may not cut corners of blocked cells."""
    h, w = navigable.shape
    node_of = -np.ones((h, w), np.int64)
    node_of[navigable] = np.arange(int(navigable.sum()))
    pad = np.pad(navigable, 2, constant_values=False)

    def nav(dr: int, dc: int) -> np.ndarray:
        return pad[2 + dr:2 + dr + h, 2 + dc:2 + dc + w]

    rows, cols, weights = [], [], []
    for dr, dc in _OFFSETS:
        ok = navigable & nav(dr, dc)
        # the cells the move's straight segment passes through must be navigable too
        sr, sc = int(np.sign(dr)), int(np.sign(dc))
        if abs(dr) == 1 and abs(dc) == 1:
            ok &= nav(dr, 0) & nav(0, dc)
        elif abs(dc) == 2:
            ok &= nav(0, sc) & nav(dr, sc)
        elif abs(dr) == 2:
            ok &= nav(sr, 0) & nav(sr, dc)
        r, c = np.nonzero(ok)
        rows.append(node_of[r, c])
        cols.append(node_of[r + dr, c + dc])
        weights.append(np.full(len(r), cell * np.hypot(dr, dc)))
    n = int(navigable.sum())
    graph = coo_matrix((np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)).tocsr()
    return node_of, graph


#: Bytes a grid cell costs while the grid is built (masks, the float32 distance transform, int32
#: labels: ~15) and while its geodesic graph is (8 edges of int32 pairs and float64 weights
#: per navigable cell) -- an estimate, rounded up.
GRID_BYTES_PER_CELL = 160
#: The memory a navigation grid may take: 4 GiB is a 259 m x 259 m floor at 5 cm cells.
MAX_GRID_BYTES = 4 * 2**30


def check_grid_size(scene: Scene, h: int, w: int, cell: float) -> None:
    """SceneFormatError (before anything is allocated) when an h x w grid would exceed MAX_GRID_BYTES."""
    need = float(h) * float(w) * GRID_BYTES_PER_CELL
    if need > MAX_GRID_BYTES:
        size = scene.bounds[1] - scene.bounds[0]
        raise SceneFormatError(f"scene {scene.name!r}: a navigation grid of {h} x {w} cells ({cell:g} m) would need "
                               f"~{need / 2**30:.0f} GiB (limit {MAX_GRID_BYTES / 2**30:.0f} GiB); the scene spans "
                               f"{size[0]:.4g} x {size[1]:.4g} m: is it in metres? (import_scan's scale converts units)")


def rasterize_free_space(scene: Scene, params: NavGridParams) -> tuple[np.ndarray, np.ndarray]:
    """Boolean free-space grid (floor and no obstacle in the robot's slab) and its world origin."""
    cell = params.cell
    lo = scene.bounds[0, :2].astype(np.float64) - 2 * cell
    hi = scene.bounds[1, :2].astype(np.float64) + 2 * cell
    w, h = (np.ceil((hi - lo) / cell).astype(int) + 1)
    check_grid_size(scene, int(h), int(w), cell)
    tri = scene.vertices[scene.faces].astype(np.float64)  # (F, 3, 3)
    mesh = scene.mesh
    normals = np.asarray(mesh.face_normals)
    floor = scene.floor_height
    zc = tri[:, :, 2].mean(1)
    is_floor = (normals[:, 2] > 0.9) & (np.abs(zc - floor) < 0.5 * params.step_height + 0.02)
    floor_mask = _fill_triangles(tri[is_floor, :, :2], lo, cell, (h, w))
    # obstacles: everything in the slab, clipped with trimesh so tall walls and low tables both count
    band_lo, band_hi = floor + params.step_height, floor + params.robot_height
    slab = _clip_to_slab(mesh, band_lo, band_hi)
    obstacle = _fill_triangles(slab[:, :, :2], lo, cell, (h, w))
    return floor_mask & ~obstacle, lo


def _clip_to_slab(mesh: trimesh.Trimesh, z_lo: float, z_hi: float) -> np.ndarray:
    """Triangles (T, 3, 3) of the mesh clipped to z_lo <= z <= z_hi."""
    tri = mesh.vertices[mesh.faces]
    keep = (tri[:, :, 2].max(1) >= z_lo) & (tri[:, :, 2].min(1) <= z_hi)
    if not keep.any():
        return np.zeros((0, 3, 3))
    v, f = np.asarray(mesh.vertices), np.asarray(mesh.faces)[keep]
    for normal, origin in (([0, 0, 1], [0, 0, z_lo]), ([0, 0, -1], [0, 0, z_hi])):
        if len(f) == 0:
            break
        v, f = trimesh.intersections.slice_faces_plane(v, f, plane_normal=normal, plane_origin=origin)[:2]
    return np.asarray(v)[np.asarray(f)] if len(f) else np.zeros((0, 3, 3))


def _fill_triangles(tri2d: np.ndarray, lo: np.ndarray, cell: float, shape: tuple[int, int]) -> np.ndarray:
    """Mark every cell a 2-D triangle covers, including degenerate (edge-on) triangles."""
    mask = np.zeros(shape, np.uint8)
    if len(tri2d) == 0:
        return mask.astype(bool)
    # pixel coordinates with cell centres at integers
    px = np.round(((tri2d - lo) / cell - 0.5) * (1 << _SUBPIXEL)).astype(np.int32)
    for t in px:
        cv2.fillConvexPoly(mask, t, 1, lineType=cv2.LINE_8, shift=_SUBPIXEL)
    cv2.polylines(mask, list(px), True, 1, lineType=cv2.LINE_8, shift=_SUBPIXEL)
    return mask.astype(bool)
