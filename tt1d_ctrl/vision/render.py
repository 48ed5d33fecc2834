"""Rendering landmarks as textured markers into 8-bit camera images.

Each marker (:mod:`tt1d_ctrl.vision.markers`) is drawn where a camera at a given pose
would see its *front* (posters have blank backs), in far-to-near order. How the world
looks, its noise and its occlusions are :class:`RenderParams`
(:mod:`tt1d_ctrl.vision.render_params`); it and
:func:`~tt1d_ctrl.vision.markers.marker_textures` are re-exported here.

Speed. A frame is composited, not ray-cast: a precomputed background (the mirror's
annulus for :class:`~tt1d_ctrl.vision.camera.OmniCamera`), then each marker through
``cv2.remap`` of its texture into its own bounding box only. The remap table is
exact: the ray of every fourth pixel of the box is intersected with the marker's
plane (vectorised over all markers at once) and the texture coordinates are
interpolated bilinearly in between (``cv2.resize``), which is accurate to
~0.01 px for markers of tens of pixels. (A homography through the four projected
corners is not: the unified model bends the marker's rows into arcs, errors up to
2 px.) The texture is chosen from a mipmap so that minification stays below 2x.
Image noise is added from a precomputed noise field at a random offset (saturating
``cv2.add``/``cv2.subtract`` of its positive and negative parts), blur is applied
to the markers' boxes only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from tt1d_ctrl.vision.camera_base import Camera
from tt1d_ctrl.vision.markers import _TEXTURE, MarkerScene, _mipmap, marker_textures
from tt1d_ctrl.vision.omni_camera import OmniCamera
from tt1d_ctrl.vision.perspective_camera import PerspectiveCamera
from tt1d_ctrl.vision.render_params import RenderParams

__all__ = ["Frame", "RenderParams", "Renderer", "marker_textures"]

_CELLS = ((28, 8), (64, 12), (np.inf, 16))  # box size (px) -> exact grid points


def _cells(size: NDArray) -> NDArray[np.int_]:
    """Grid points per side of the exact texture map of boxes of ``size`` px."""
    out = np.full(np.shape(size), _CELLS[-1][1])
    for limit, cells in reversed(_CELLS[:-1]):
        out = np.where(size <= limit, cells, out)
    return out


_BACKGROUND, _BLIND, _OCCLUDER = 118, 40, 25  # grey levels


@dataclass(slots=True, eq=False)
class Frame:
    """One rendered image and what ground truth needs to interpret it.

    Attributes
    ----------
    image : ndarray of uint8, shape (height, width)
    pose : ndarray, shape (3,)
        True camera pose (m, m, rad).
    drawn : ndarray of int, shape (m,)
        Markers drawn (at least partly visible), far to near.
    boxes : ndarray of int, shape (m, 4)
        Their bounding boxes ``(x0, y0, x1, y1)`` (px, exclusive ends).
    """

    image: NDArray[np.uint8]
    pose: NDArray[np.float64]
    drawn: NDArray[np.int_]
    boxes: NDArray[np.int_]


class Renderer(MarkerScene):
    """Draws the markers of a set of landmarks as a camera on the robot sees them.

    Where rays meet the markers (:meth:`texture_coordinates`, :meth:`world_points`)
    is :class:`~tt1d_ctrl.vision.markers.MarkerScene`'s.

    Parameters
    ----------
    camera : Camera
        :class:`~tt1d_ctrl.vision.camera.OmniCamera` or
        :class:`~tt1d_ctrl.vision.camera.PerspectiveCamera`.
    landmarks : array_like, shape (n, 3)
        Marker centres (m): planar position and height above the ground.
    params : RenderParams
        Appearance, noise and occlusion.
    """

    def __init__(
        self, camera: Camera, landmarks: ArrayLike, params: RenderParams
    ) -> None:
        super().__init__(camera, landmarks)
        self.params = params
        n = len(self.landmarks)
        self._rng = np.random.default_rng(params.seed)
        self.textures = [_mipmap(t) for t in marker_textures(n, self._rng)]
        w, h = camera.image_size
        self._mask = camera.view_mask()
        self.background = np.where(self._mask > 0, _BACKGROUND, 0).astype(np.uint8)
        if isinstance(camera, OmniCamera):
            blind = np.zeros_like(self._mask)
            c = (round(camera.center[0]), round(camera.center[1]))
            cv2.circle(blind, c, int(np.ceil(camera.blind_radius)), 255, -1)
            self.background[blind > 0] = _BLIND
        pad = 64
        field = self._rng.normal(0.0, max(params.noise, 0.0), (h + pad, w + pad))
        field = np.rint(field)
        self._noise_pos = np.clip(field, 0, 255).astype(np.uint8)
        self._noise_neg = np.clip(-field, 0, 255).astype(np.uint8)
        self._hidden = np.zeros(n, dtype=bool)
        if isinstance(camera, OmniCamera):
            self._radii = (camera.blind_radius, camera.rim_radius)
        else:  # no rim: "crossing" means leaving the image, handled by clipping
            self._radii = (-np.inf, np.inf)
        self.frames_rendered = 0

    # -- geometry -------------------------------------------------------------------
    def ground_truth(
        self, frame: Frame, uv: ArrayLike
    ) -> tuple[NDArray[np.int_], NDArray[np.float64]]:
        """The marker and world point imaged at each pixel of a rendered frame.

        Parameters
        ----------
        frame : Frame
            A frame from :meth:`render`.
        uv : array_like, shape (n, 2)
            Pixels (e.g. detected keypoints).

        Returns
        -------
        marker : ndarray of int, shape (n,)
            Index of the nearest drawn marker whose square contains the pixel's ray,
            -1 where none does (background).
        points : ndarray, shape (n, 3)
            The world point (m) seen there; nan where ``marker`` is -1.
        """
        p = np.atleast_2d(np.asarray(uv, dtype=float))
        n, m = len(p), len(frame.drawn)
        marker = np.full(n, -1)
        points = np.full((n, 3), np.nan)
        if n == 0 or m == 0:
            return marker, points
        pi, mi = np.meshgrid(np.arange(n), np.arange(m), indexing="ij")
        b = frame.boxes[mi]
        near = (p[pi, 0] >= b[..., 0] - 1) & (p[pi, 0] <= b[..., 2])
        near &= (p[pi, 1] >= b[..., 1] - 1) & (p[pi, 1] <= b[..., 3])
        pi, mi = pi[near], frame.drawn[mi[near]]
        st, depth = self.texture_coordinates(frame.pose, p[pi], mi)
        half = self.params.marker_size / 2
        with np.errstate(invalid="ignore"):
            inside = np.all(np.abs(st) <= half, axis=1) & np.isfinite(depth)
        best = np.full(n, np.inf)
        for k in np.flatnonzero(inside):  # nearest marker along each ray
            if depth[k] < best[pi[k]]:
                best[pi[k]], marker[pi[k]] = depth[k], mi[k]
                points[pi[k]] = self.world_points([mi[k]], st[k])[0]
        return marker, points

    # -- drawing --------------------------------------------------------------------
    def _visible_markers(self, pose: NDArray[np.float64]):
        """Markers facing the camera with all four corners in view, and corners."""
        centre, normal, axis_s = self._local_planes(pose)
        half = self.params.marker_size / 2
        facing = (centre * normal).sum(1) < 0  # the camera is on the front side
        signs = np.array([[-1, 1], [1, 1], [1, -1], [-1, -1]], float) * half
        corners = (
            centre[:, None, :]
            + signs[None, :, :1] * axis_s[:, None, :]
            + signs[None, :, 1:] * np.array([0.0, 0.0, 1.0])
        )
        uv, vis = self.camera.project_local(corners.reshape(-1, 3))
        uv, vis = uv.reshape(-1, 4, 2), vis.reshape(-1, 4).all(1) & facing
        vis &= ~self._hidden
        dist = np.linalg.norm(centre, axis=1)
        order = np.argsort(-dist)
        return [i for i in order if vis[i]], uv

    def texture(self, i: int, size: float) -> NDArray[np.uint8]:
        """Marker i's mipmap level for a box of ``size`` px: minified at most 2x.

        Parameters
        ----------
        i : int
            Marker index.
        size : float
            Side (px) of the marker's box in the image.

        Returns
        -------
        ndarray of uint8, shape (k, k)
            The smallest level (``k`` from 64 down to 8, halving) with ``k >= size``;
            the full 64x64 texture if none is smaller.
        """
        levels = self.textures[i]
        lvl = 0
        while lvl + 1 < len(levels) and levels[lvl + 1].shape[0] >= size:
            lvl += 1
        return levels[lvl]

    def _update_occlusions(self) -> None:
        p = self.params
        if p.occlusion_fraction <= 0:
            return
        leave = 1.0 / p.occlusion_frames  # probability a hidden marker reappears
        enter = leave * p.occlusion_fraction / (1.0 - p.occlusion_fraction)
        u = self._rng.random(len(self._hidden))
        self._hidden = np.where(self._hidden, u >= leave, u < enter)

    def render(self, pose: ArrayLike) -> Frame:
        """Render the view from ``pose``.

        Parameters
        ----------
        pose : array_like, shape (3,)
            True camera pose (m, m, rad).

        Returns
        -------
        Frame
            The 8-bit image and the markers drawn.
        """
        pose = np.asarray(pose, dtype=float)
        p = self.params
        self._update_occlusions()
        img = self.background.copy()
        h, w = img.shape
        idx, boxes = self._layout(pose)
        if len(idx):
            self._draw_all(img, pose, idx, boxes)
        t = self.frames_rendered * p.period
        if p.occluder_width > 0 and t >= p.occluder_start - 1e-9:
            self._draw_occluder(img)
        if p.noise > 0:
            dy, dx = self._rng.integers(0, 64, 2)
            cv2.add(img, self._noise_pos[dy : dy + h, dx : dx + w], dst=img)
            cv2.subtract(img, self._noise_neg[dy : dy + h, dx : dx + w], dst=img)
        self.frames_rendered += 1
        clipped = boxes.copy()
        clipped[:, [0, 2]] = np.clip(boxes[:, [0, 2]], 0, w)
        clipped[:, [1, 3]] = np.clip(boxes[:, [1, 3]], 0, h)
        return Frame(img, pose.copy(), idx, clipped)

    def _layout(self, pose: NDArray[np.float64]) -> tuple[NDArray, NDArray]:
        """Markers to draw (far to near) and their boxes ``(x0, y0, x1, y1)`` (px).

        A box is the corners' bounding box widened so that the outermost points of
        its C x C grid of exact texture coordinates lie beyond the marker
        (``cv2.resize`` clamps half a cell at the edges). C grows with the size
        (:data:`_CELLS`) so that the interpolated map stays within ~0.05 px.
        """
        drawn, uv = self._visible_markers(pose)
        if not drawn:
            return np.zeros(0, int), np.zeros((0, 4), int)
        idx = np.array(drawn)
        lo, hi = uv[idx].min(1), uv[idx].max(1)
        size = hi - lo
        ok = (size.max(1) <= self.params.max_marker_px) & (size.min(1) >= 2)
        idx, lo, hi, size = idx[ok], lo[ok], hi[ok], size[ok]
        cells = _cells(size.max(1))
        box = np.ceil((size + 3) * (cells / (cells - 1))[:, None]).astype(int)
        x0 = np.floor((lo + hi) / 2 - box / 2).astype(int)
        return idx, np.column_stack((x0, x0 + box))

    def _draw_all(self, img: NDArray[np.uint8], pose, idx, boxes) -> None:
        """Exact texture coordinates on each box's grid, then remap (module doc)."""
        m = len(idx)
        x0, y0 = boxes[:, 0], boxes[:, 1]
        W, H = boxes[:, 2] - x0, boxes[:, 3] - y0
        n_px = np.maximum(W, H)
        cells = _cells(n_px)
        counts = cells * cells
        first = np.cumsum(counts) - counts
        owner = np.repeat(np.arange(m), counts)  # every grid point of every box
        local = np.arange(counts.sum()) - first[owner]
        C = cells[owner]
        pix = np.column_stack(  # where cv2.resize puts the grid points
            (
                x0[owner] + (local % C + 0.5) * W[owner] / C - 0.5,
                y0[owner] + (local // C + 0.5) * H[owner] / C - 0.5,
            )
        )
        st, _ = self.texture_coordinates(pose, pix, idx[owner])
        # mipmap level: the smallest texture at least as large as the box
        side = _TEXTURE >> np.clip(np.floor(np.log2(_TEXTURE / n_px)), 0, 3).astype(int)
        a, sd = self.params.marker_size, side[owner]
        grid = np.empty((len(pix), 2), np.float32)
        grid[:, 0] = (st[:, 0] / a + 0.5) * sd - 0.5
        grid[:, 1] = (0.5 - st[:, 1] / a) * sd - 0.5
        np.nan_to_num(grid, copy=False, nan=-1e3)
        hgt, wid = img.shape
        c0 = np.maximum(boxes[:, :2], 0)
        c1 = np.minimum(boxes[:, 2:], (wid, hgt))
        ok = np.all(c1 - c0 >= 2, axis=1)
        r0, r1 = self._radii
        c = self.camera.center
        # distance from the projection centre to the nearest and farthest box point
        near = np.hypot(
            np.maximum(np.maximum(x0 - c[0], c[0] - boxes[:, 2]), 0),
            np.maximum(np.maximum(y0 - c[1], c[1] - boxes[:, 3]), 0),
        )
        far = np.hypot(
            np.maximum(np.abs(x0 - c[0]), np.abs(boxes[:, 2] - c[0])),
            np.maximum(np.abs(y0 - c[1]), np.abs(boxes[:, 3] - c[1])),
        )
        cross = (near < r0 + 1) | (far > r1 - 1)
        blur = self.params.blur
        lvl = np.log2(_TEXTURE // side).astype(int).tolist()
        rows = zip(
            np.flatnonzero(ok).tolist(),
            idx[ok].tolist(),
            boxes[ok].tolist(),
            c0[ok].tolist(),
            c1[ok].tolist(),
            strict=True,
        )
        for j, i, (bx0, by0, bx1, by1), (cx0, cy0), (cx1, cy1) in rows:
            n = cells[j]
            g = grid[first[j] : first[j] + n * n].reshape(n, n, 2)
            full = cv2.resize(g, (bx1 - bx0, by1 - by0), interpolation=cv2.INTER_LINEAR)
            roi = img[cy0:cy1, cx0:cx1]
            cv2.remap(
                self.textures[i][lvl[j]],
                full[cy0 - by0 : cy1 - by0, cx0 - bx0 : cx1 - bx0],
                None,
                cv2.INTER_LINEAR,
                dst=roi,
                borderMode=cv2.BORDER_TRANSPARENT,
            )
            if blur > 0:
                cv2.GaussianBlur(roi, (0, 0), blur, dst=roi)
            if cross[j]:  # the box may reach beyond the rim or into the blind disc
                mask = self._mask[cy0:cy1, cx0:cx1]
                np.copyto(roi, self.background[cy0:cy1, cx0:cx1], where=mask == 0)

    def _draw_occluder(self, img: NDArray[np.uint8]) -> None:
        p, cam = self.params, self.camera
        lo = p.occluder_bearing - p.occluder_width / 2
        hi = p.occluder_bearing + p.occluder_width / 2
        if isinstance(cam, OmniCamera):
            sign = -1.0 if cam.mirrored else 1.0
            a0, a1 = sorted(np.degrees(cam.forward + sign * np.array([lo, hi])))
            c = (round(cam.center[0]), round(cam.center[1]))
            r = int(cam.rim_radius) + 2
            cv2.ellipse(img, c, (r, r), 0.0, a0, a1, _OCCLUDER, -1)
            cv2.circle(img, c, int(np.ceil(cam.blind_radius)), _BLIND, -1)
        else:
            assert isinstance(cam, PerspectiveCamera)
            fx, cx = cam.K[0, 0], cam.K[0, 2]
            lo_u = int(np.floor(cx + fx * math.tan(max(lo, -1.5))))
            hi_u = int(np.ceil(cx + fx * math.tan(min(hi, 1.5))))
            img[:, max(lo_u, 0) : max(hi_u, 0)] = _OCCLUDER
