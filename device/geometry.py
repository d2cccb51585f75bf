"""Constraint geometry: exact closest point on a dense polyline (Eq. 2.14–2.15, Fig. 2.11) and walls.

The thesis compares the tip with every stored sample each step (`Polyline.closest_bruteforce`, O(M),
returns the nearest *sample*).  `Polyline.closest` returns the exact Euclidean closest point *on the
polyline* (orthogonal projection onto the nearest segment, clamped to its ends) in O(log M):

  * spatial index = a bounding-volume hierarchy over runs of consecutive segments: LEAF segments per leaf
    box, leaves padded to a power of two and merged pairwise into an implicit binary heap of axis-aligned
    boxes (vectorised numpy, O(M)) plus a clearance table (numba); 100k points build in ~0.3 s;
  * query = branch and bound in a numba kernel: a box is opened only if its squared distance to the point
    is below the best squared distance so far, nearer child first; leaves project onto their segments.
    It is exact for every point, inside or far outside the path's bounding box (no fallback needed);
  * warm start: the leaf of the segment found by the previous call is projected first (at 1 kHz the tip
    moves micrometres per step, so this bound is tight), and the search starts not at the root but at the
    smallest ancestor A of that leaf j whose clearance certifies the answer: with e = dist(p, box_j) and
    Δ(j, A) ≤ dist(box_j, any segment outside A) (precomputed from leaf boxes), the triangle inequality
    gives dist(p, s') ≥ Δ(j, A) − e for every s' outside A, so if the best distance so far ≤ Δ(j, A) − e
    nothing outside A can be closer.

Hand-written because no library gives exact point-to-polyline queries at ~1 µs from Python (scipy's
cKDTree indexes points, not segments, and costs ~10 µs per call from Python).  The kernel holds the GIL
(no `nogil`), so the traversal stack kept inside the index array is safe when threads share a Polyline
(they then share the warm-start hint too: still exact, only slower).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

LEAF = 8  # segments per leaf box


# Memory layout (one array, because numba's per-array dispatch cost dominates a 1 µs call):
#   geo (float64, rows × 5): rows [0, nseg) segments (ax, ay, dx, dy, 1/|d|²); rows [nseg, nseg + nbox) boxes
#       (xmin, ymin, xmax, ymax, 0) of the implicit heap (children of node k: 2k+1, 2k+2); then the
#       traversal stack (squared distance, node id); then the clearance table Δ(j, u) for leaf j and its
#       ancestor u levels up, CLR_W values per leaf over CLR_W/5 rows; the last two rows are the header
#       [hint segment, first leaf node, nseg, nbox, first Δ row], [tree depth, 0, 0, 0, 0] (integers
#       stored exactly as floats).
CLR_W = 25  # Δ slots per leaf (≥ tree depth + 1: 2^24 leaves is far beyond any path)


@njit(cache=True, inline="always")
def _box_d2(geo, row, x, y):
    dx = max(geo[row, 0] - x, x - geo[row, 2], 0.0)
    dy = max(geo[row, 1] - y, y - geo[row, 3], 0.0)
    return dx * dx + dy * dy


@njit(cache=True, inline="always")
def _project(geo, i, x, y):
    t = min(max(((x - geo[i, 0]) * geo[i, 2] + (y - geo[i, 1]) * geo[i, 3]) * geo[i, 4], 0.0), 1.0)
    qx = geo[i, 0] + t * geo[i, 2]
    qy = geo[i, 1] + t * geo[i, 3]
    return qx, qy, (x - qx) ** 2 + (y - qy) ** 2


@njit(cache=True)
def _closest_kernel(x, y, geo):
    """Exact closest point on the segments by branch and bound; returns (qx, qy, segment, distance)."""
    if not (math.isfinite(x) and math.isfinite(y)):
        return math.nan, math.nan, -1, math.nan
    hdr = geo.shape[0] - 2
    first_leaf, nseg, nbox, clr = int(geo[hdr, 1]), int(geo[hdr, 2]), int(geo[hdr, 3]), int(geo[hdr, 4])
    depth = int(geo[hdr + 1, 0])
    sd = nseg + nbox  # first row of the stack's squared distances
    best = math.inf
    bi = -1
    bqx = 0.0
    bqy = 0.0
    start = 0
    done_leaf = -1
    h = int(geo[hdr, 0])
    if 0 <= h < nseg:  # warm start: the previous answer's leaf, then the smallest certified ancestor
        j = h // LEAF
        for i in range(j * LEAF, min(j * LEAF + LEAF, nseg)):
            qx, qy, d2 = _project(geo, i, x, y)
            if d2 < best:
                best, bi, bqx, bqy = d2, i, qx, qy
        done_leaf = first_leaf + j
        reach = math.sqrt(best) + math.sqrt(_box_d2(geo, nseg + done_leaf, x, y))
        row = clr + j * (CLR_W // 5)
        u = 0
        while u < depth and geo[row + u // 5, u % 5] < reach:
            u += 1
        start = ((done_leaf + 1) >> u) - 1
    sp = 1
    geo[sd, 0] = _box_d2(geo, nseg + start, x, y)
    geo[sd, 1] = start
    while sp > 0:
        sp -= 1
        node = int(geo[sd + sp, 1])
        if geo[sd + sp, 0] >= best or node == done_leaf:
            continue
        if node >= first_leaf:
            i0 = (node - first_leaf) * LEAF
            for i in range(i0, min(i0 + LEAF, nseg)):
                qx, qy, d2 = _project(geo, i, x, y)
                if d2 < best:
                    best, bi, bqx, bqy = d2, i, qx, qy
        else:
            c1 = 2 * node + 1
            c2 = c1 + 1
            l1 = _box_d2(geo, nseg + c1, x, y)
            l2 = _box_d2(geo, nseg + c2, x, y)
            if l1 > l2:
                c1, c2, l1, l2 = c2, c1, l2, l1
            if l2 < best:  # farther child first on the stack, so the nearer one is opened first
                geo[sd + sp, 0] = l2
                geo[sd + sp, 1] = c2
                sp += 1
            if l1 < best:
                geo[sd + sp, 0] = l1
                geo[sd + sp, 1] = c1
                sp += 1
    geo[hdr, 0] = bi
    return bqx, bqy, bi, math.sqrt(best)


@njit(cache=True)
def _box_box(box, a, b):
    dx = max(box[a, 0] - box[b, 2], box[b, 0] - box[a, 2], 0.0)
    dy = max(box[a, 1] - box[b, 3], box[b, 1] - box[a, 3], 0.0)
    return math.sqrt(dx * dx + dy * dy)


@njit(cache=True)
def _clearance_table(box, first_leaf, n_leaves, depth, out):
    """out[j, u] = min distance from leaf j's box to the leaf boxes outside its ancestor u levels up."""
    stack = np.empty(4 * depth + 8, dtype=np.int64)
    for j in range(n_leaves):
        leaf = first_leaf + j
        acc = math.inf
        out[j, depth] = acc  # the root: nothing outside
        for u in range(depth - 1, -1, -1):
            anc = ((leaf + 1) >> u) - 1
            sib = anc + 1 if anc % 2 == 1 else anc - 1  # left children are odd in the heap
            sp = 1
            stack[0] = sib
            while sp > 0:
                sp -= 1
                node = stack[sp]
                if _box_box(box, leaf, node) >= acc:
                    continue
                if node >= first_leaf:
                    acc = _box_box(box, leaf, node)
                else:
                    stack[sp] = 2 * node + 1
                    stack[sp + 1] = 2 * node + 2
                    sp += 2
            out[j, u] = acc


@njit(cache=True)
def _closest_many_kernel(xs, ys, geo, out_q, out_seg, out_d):
    for k in range(xs.size):
        qx, qy, i, d = _closest_kernel(xs[k], ys[k], geo)
        out_q[k, 0] = qx
        out_q[k, 1] = qy
        out_seg[k] = i
        out_d[k] = d


def _build_boxes(points: np.ndarray, nseg: int) -> tuple[np.ndarray, int]:
    """Implicit heap of boxes (xmin, ymin, xmax, ymax); returns (boxes, index of the first leaf)."""
    n_leaves = -(-nseg // LEAF)
    n_leaves2 = 1 << max(0, (n_leaves - 1).bit_length())
    a, b = points[:nseg], points[1 : nseg + 1]
    lo = np.full((n_leaves2 * LEAF, 2), np.inf)
    hi = np.full((n_leaves2 * LEAF, 2), -np.inf)
    lo[:nseg], hi[:nseg] = np.minimum(a, b), np.maximum(a, b)
    level = np.concatenate(
        [lo.reshape(n_leaves2, LEAF, 2).min(axis=1), hi.reshape(n_leaves2, LEAF, 2).max(axis=1)], axis=1
    )
    levels = [level]
    while len(level) > 1:
        left, right = level[0::2], level[1::2]
        level = np.concatenate([np.minimum(left[:, :2], right[:, :2]), np.maximum(left[:, 2:], right[:, 2:])], axis=1)
        levels.append(level)
    return np.ascontiguousarray(np.concatenate(levels[::-1])), n_leaves2 - 1


class Polyline:
    """Dense path through `points`; segment i joins points[i] and points[i+1].

    Builds the bounding-volume hierarchy and clearance table used by `closest` (Eq. 2.14–2.15, exact).

    Parameters
    ----------
    points : numpy.ndarray
        Shape (M, 2), M ≥ 2, finite coordinates (m).

    Raises
    ------
    ValueError
        If `points` is not an (M, 2) array with M ≥ 2 or has non-finite values.
    """

    def __init__(self, points: np.ndarray):
        p = np.ascontiguousarray(points, dtype=float)
        if p.ndim != 2 or p.shape[1] != 2 or p.shape[0] < 2:
            raise ValueError(f"points: expected an (M, 2) array with M ≥ 2, got shape {p.shape}")
        if not np.all(np.isfinite(p)):
            raise ValueError("points: all coordinates must be finite")
        self.points = p
        d = p[1:] - p[:-1]
        l2 = np.einsum("ij,ij->i", d, d)
        inv = np.divide(1.0, l2, out=np.zeros_like(l2), where=l2 > 0)  # repeated point: t = 0
        seg = np.column_stack([p[:-1], d, inv])
        self.n_segments = nseg = len(seg)
        box, first_leaf = _build_boxes(p, nseg)
        depth = (first_leaf + 1).bit_length() - 1  # leaves are `depth` levels below the root
        n_leaves = -(-nseg // LEAF)
        clr = np.zeros((n_leaves, CLR_W))
        _clearance_table(box, first_leaf, n_leaves, depth, clr)
        n_stack = 2 * depth + 4  # each level pushes at most two and pops one
        clr_row = nseg + len(box) + n_stack
        hdr = clr_row + n_leaves * CLR_W // 5
        self._geo = np.zeros((hdr + 2, 5))
        self._geo[:nseg] = seg
        self._geo[nseg : nseg + len(box), :4] = box
        self._geo[clr_row:hdr] = clr.reshape(-1, 5)
        self._geo[hdr] = (-1, first_leaf, nseg, len(box), clr_row)
        self._geo[hdr + 1, 0] = depth
        self._hint = (hdr, 0)
        self.closest(float(p[0, 0]), float(p[0, 1]))  # compile / warm the kernel now
        self._geo[self._hint] = -1

    def closest(self, x: float, y: float) -> tuple[float, float, int, float]:
        """Return the exact closest point on the polyline (Eq. 2.14–2.15, on the segments, not the samples).

        Parameters
        ----------
        x, y : float
            Query point (m).

        Returns
        -------
        tuple of (float, float, int, float)
            (qx, qy, segment_index, distance): closest point (m), its segment, distance (m).
            NaN/inf input gives (NaN, NaN, −1, NaN).
        """
        return _closest_kernel(x, y, self._geo)

    def closest_many(self, xs: np.ndarray, ys: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Vectorised `closest` for finite point arrays.

        Parameters
        ----------
        xs, ys : numpy.ndarray
            Query coordinates (m), same length N, finite.

        Returns
        -------
        q : numpy.ndarray
            Shape (N, 2), closest points (m).
        segment : numpy.ndarray
            Shape (N,), int64 segment indices.
        distance : numpy.ndarray
            Shape (N,), distances (m).

        Raises
        ------
        ValueError
            If the arrays differ in length or hold non-finite values.
        """
        xs = np.ascontiguousarray(xs, dtype=float).ravel()
        ys = np.ascontiguousarray(ys, dtype=float).ravel()
        if xs.shape != ys.shape or not (np.all(np.isfinite(xs)) and np.all(np.isfinite(ys))):
            raise ValueError("xs, ys: need finite arrays of the same length")
        q, s, d = np.empty((xs.size, 2)), np.empty(xs.size, dtype=np.int64), np.empty(xs.size)
        _closest_many_kernel(xs, ys, self._geo, q, s, d)
        return q, s, d

    def closest_bruteforce(self, x: float, y: float) -> tuple[float, float, int, float]:
        """Return the nearest stored sample over all M points: the thesis's method (Eq. 2.14), O(M) in numpy.

        Parameters
        ----------
        x, y : float
            Query point (m).

        Returns
        -------
        tuple of (float, float, int, float)
            (px, py, sample_index, distance): nearest sample (m), its index, distance (m).
        """
        d2 = (self.points[:, 0] - x) ** 2 + (self.points[:, 1] - y) ** 2
        i = int(np.argmin(d2))
        return float(self.points[i, 0]), float(self.points[i, 1]), i, math.sqrt(float(d2[i]))

    @property
    def length(self) -> float:
        """float: Arc length of the polyline (m)."""
        return float(np.sum(np.hypot(self._geo[: self.n_segments, 2], self._geo[: self.n_segments, 3])))


class Wall:
    """Straight wall line through (px, py); the forbidden half-plane lies on the side of the normal.

    Parameters
    ----------
    px, py : float
        A point on the wall line (m).
    nx, ny : float
        Normal pointing into the forbidden region (any non-zero length; stored normalised).

    Raises
    ------
    ValueError
        If a value is not finite or the normal is zero.
    """

    def __init__(self, px: float, py: float, nx: float, ny: float):
        vals = {"px": px, "py": py, "nx": nx, "ny": ny}
        for name, v in vals.items():
            if not math.isfinite(v):
                raise ValueError(f"{name}: must be finite, got {v!r}")
        norm = math.hypot(nx, ny)
        if norm == 0.0:
            raise ValueError("nx, ny: the wall normal must be non-zero")
        self.px, self.py = float(px), float(py)
        self.nx, self.ny = float(nx) / norm, float(ny) / norm  # unit normal INTO the forbidden region

    def depth(self, x: float, y: float) -> float:
        """Return the signed distance along the normal (penetration depth, Eq. 2.19).

        Parameters
        ----------
        x, y : float
            Point (m).

        Returns
        -------
        float
            Signed distance (m); > 0 inside the forbidden region.
        """
        return (x - self.px) * self.nx + (y - self.py) * self.ny

    def project(self, x: float, y: float) -> tuple[float, float]:
        """Return the orthogonal projection onto the wall line (x_eq of Eq. 2.19).

        Parameters
        ----------
        x, y : float
            Point (m).

        Returns
        -------
        tuple of float
            Projected point (m).
        """
        d = (x - self.px) * self.nx + (y - self.py) * self.ny
        return x - d * self.nx, y - d * self.ny

    def __repr__(self) -> str:
        return f"Wall(px={self.px!r}, py={self.py!r}, nx={self.nx!r}, ny={self.ny!r})"
