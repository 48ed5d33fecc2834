"""Rendered camera images for the runtime controller, and their ground truth.

:class:`RenderedSensor` renders the three views (:mod:`tt1d_ctrl.vision.render`) and
makes the :class:`~tt1d_ctrl.vision.tracking.FeatureTracker` of the target and
auxiliary images (what a robot's user makes from its recorded reference images), which
the runtime controller owns and steps on each rendered current image
(:meth:`RenderedSensor.observe`); pixels become bearings with the camera the robot
knows (:mod:`tt1d_ctrl.vision.camera`). ``index`` numbers the correspondences, not
landmarks.

Ground truth enters only the statistics: the world point of each correspondence is
where the ray of its target-image keypoint meets the marker it lies on, and the
errors of the tracked pixels (reprojection) and bearings against it are recorded at
every step, with the time spent rendering and tracking.
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Final

import cv2
import numpy as np
from numpy.typing import NDArray

from tt1d_ctrl.conventions import bearings, wrap_angle
from tt1d_ctrl.runtime.observation import Image
from tt1d_ctrl.runtime.sensor_params import SensorParams
from tt1d_ctrl.vision.camera_params import CameraParams, make_camera
from tt1d_ctrl.vision.render import Renderer, RenderParams
from tt1d_ctrl.vision.tracker_factory import make_tracker, tracker_params

__all__ = ["FrameSink", "FrameWriter", "RenderedSensor", "check_video"]

#: Receives ``(step, annotated BGR image)`` for every measured frame.
FrameSink = Callable[[int, NDArray[np.uint8]], None]

_TARGET = np.zeros(3)


class RenderedSensor:
    """Bearing triplets from rendered, matched and tracked images.

    Parameters
    ----------
    landmarks : ndarray, shape (n, 3)
        Marker centres (m).
    camera1 : ndarray, shape (3,)
        True pose of the auxiliary view (m, m, rad).
    camera : CameraParams
        Camera model, appearance, occlusion and tracking settings.
    sensor : SensorParams
        ``min_gap`` of the verification.
    start : ndarray, shape (3,), optional
        Pose of the first current view; matched to the target like camera 1 when it
        is not camera 1 (default: it is).
    seed : int
        Seed of the patterns, image noise, occlusions and RANSAC.
    period : float
        Time between frames (s), to time the occluder.
    frames : FrameSink, optional
        Called with every annotated frame (``--save-frames``, ``--video``).
    """

    def __init__(
        self,
        landmarks: NDArray[np.float64],
        camera1: NDArray[np.float64],
        camera: CameraParams,
        sensor: SensorParams,
        *,
        start: NDArray[np.float64] | None = None,
        seed: int = 0,
        period: float = 0.1,
        frames: FrameSink | None = None,
    ) -> None:
        cv2.setNumThreads(1)  # small images: threads only add synchronisation
        self.camera = make_camera(camera)
        rp = RenderParams(
            marker_size=camera.marker_size,
            noise=camera.noise,
            blur=camera.blur,
            occluder_width=camera.occluder_width,
            occluder_bearing=camera.occluder_bearing,
            occluder_start=camera.occluder_start,
            occlusion_fraction=camera.occlusion_fraction,
            occlusion_frames=camera.occlusion_frames,
            period=period,
            seed=seed,
        )
        self.renderer = Renderer(self.camera, landmarks, rp)
        self.params = tracker_params(camera, sensor.min_gap)
        self._frames = frames
        self._period = period
        c1 = np.asarray(camera1, dtype=float)
        f1 = self.renderer.render(c1)
        f3 = self.renderer.render(_TARGET)
        fs = None
        if start is not None and not np.allclose(start, c1, rtol=0, atol=1e-9):
            fs = self.renderer.render(np.asarray(start, dtype=float))
        self.renderer.frames_rendered = 0  # the occluder's clock starts at step 0
        #: The reference images the tracker was made from (for a bag of the run).
        self.references = {"target": f3.image, "initial": f1.image}
        if fs is not None:
            self.references["start"] = fs.image
        self.tracker = make_tracker(  # bearings from the camera the robot knows
            camera,
            sensor.min_gap,
            f3.image,
            f1.image,
            seed,
            None if fs is None else fs.image,
        )
        t = self.tracker
        self.theta1, self.theta3 = t.theta1, t.theta3
        # Ground truth of each correspondence: its target keypoint's world point.
        self.marker, self.points = self.renderer.ground_truth(f3, t.target_px)
        _, p1 = self.renderer.ground_truth(f1, t.initial_px)
        self.correct = np.isfinite(self.points).all(1) & (
            np.linalg.norm(p1 - self.points, axis=1) < 0.02
        )
        self._ok: NDArray[np.bool_] = np.asarray(np.isfinite(self.points).all(axis=1))
        self.steps = 0
        self.render_time = 0.0
        self.alive: list[int] = []
        self.used: list[int] = []
        self.bearing_errors: list[NDArray[np.float64]] = []
        self.pixel_errors: list[NDArray[np.float64]] = []

    def observe(self, pose: NDArray[np.float64]) -> Image:
        """Render the current view; the runtime controller tracks it.

        Call :meth:`after_step` once the controller has stepped on it.

        Parameters
        ----------
        pose : ndarray, shape (3,)
            True pose of the current view, camera 2 (m, m, rad).

        Returns
        -------
        Image
            The rendered image (grey, uint8).
        """
        t0 = time.perf_counter()
        frame = self.renderer.render(pose)
        self.render_time += time.perf_counter() - t0
        self._pending = (np.asarray(pose, dtype=float), frame.image)
        return Image(frame.image)

    def after_step(
        self, theta2: NDArray[np.float64] | None, index: NDArray | None
    ) -> None:
        """Record the step's figures and emit the annotated frame.

        Parameters
        ----------
        theta2 : ndarray or None
            The current bearings (rad) the tracker returned, None if it lost the
            tracks this step.
        index : ndarray of int or None
            Which correspondences they are.
        """
        pose, image = self._pending
        if self._frames is not None:
            self._emit(image)
        self.steps += 1
        if theta2 is not None and index is not None:
            self._record(pose, theta2, index)

    @property
    def determined(self) -> bool:
        """Whether the last verification found the tensor determined.

        The noise floor of :class:`~tt1d_ctrl.vision.tracking.TrackerParams` included.
        """
        return self.tracker.determined

    def _record(self, pose: NDArray[np.float64], th2: NDArray, idx: NDArray) -> None:
        self.alive.append(self.tracker.n_alive)
        self.used.append(len(idx))
        ok: NDArray[np.bool_] = self._ok[idx]
        if ok.any():
            P = self.points[idx[ok]]
            self.bearing_errors.append(wrap_angle(th2[ok] - bearings(pose, P)))
            uv, _ = self.camera.project(pose, P)
            cur = self.tracker.current_px[idx[ok]]
            self.pixel_errors.append(np.linalg.norm(uv - cur, axis=1))

    def _emit(self, image: NDArray[np.uint8]) -> None:
        t = self.tracker
        text = (
            f"t = {self.steps * self._period:5.1f} s   tracks {t.n_alive}   "
            f"lost {t.lost}   recovered {t.recovered}   rejected {t.rejections}"
        )
        assert self._frames is not None
        self._frames(self.steps, t.annotate(image, text))

    def figures(self) -> dict[str, float | int | None]:
        """Tracking figures for ``summary.json`` (units in the key names).

        Returns
        -------
        dict of str to float, int or None
            Counts (correspondences, correct matches, tracks alive, losses,
            redetections, rejections), bearing errors (deg) and reprojection errors
            (px) as median and 90th percentile (None before any frame), and the mean
            render, track, verify and redetect times per frame (ms).
        """
        t = self.tracker
        n = max(self.steps, 1)

        def stat(chunks: list[NDArray], q: float, scale: float = 1.0) -> float | None:
            if not chunks:
                return None
            return float(np.percentile(np.abs(np.concatenate(chunks)), q) * scale)

        deg = 180.0 / math.pi
        return {
            "tracking_correspondences": len(t.alive),
            "tracking_correct_matches": int(self.correct.sum()),
            "tracking_tracks_alive_min": min(self.alive, default=0),
            "tracking_tracks_alive_final": self.alive[-1] if self.alive else 0,
            "tracking_triplets_used_mean": float(np.mean(self.used))
            if self.used
            else 0,
            "tracking_lost": t.lost,
            "tracking_redetections": t.redetections,
            "tracking_recovered": t.recovered,
            "tracking_reanchored": t.anchored,
            "tracking_rejected_outliers": t.rejections,
            "tracking_bearing_error_median_deg": stat(self.bearing_errors, 50, deg),
            "tracking_bearing_error_p90_deg": stat(self.bearing_errors, 90, deg),
            "tracking_reprojection_error_median_px": stat(self.pixel_errors, 50),
            "tracking_reprojection_error_p90_px": stat(self.pixel_errors, 90),
            "render_ms_per_frame": 1e3 * self.render_time / n,
            "track_ms_per_frame": 1e3 * t.times["track"] / n,
            "verify_ms_per_frame": 1e3 * t.times["verify"] / n,
            "redetect_ms_per_frame": 1e3 * t.times["recover"] / n,
        }


#: Video codec of each supported suffix.
#: Video containers and their codecs: WebM (VP9) plays in every current browser;
#: OpenCV's wheels have no H.264 encoder, so .mp4 (MPEG-4 part 2) and .avi (MJPEG)
#: play in desktop players only.
_CODECS: Final = {".webm": "VP90", ".mp4": "mp4v", ".avi": "MJPG"}


@contextmanager
def _stderr_silenced() -> Iterator[None]:
    """Send file descriptor 2 to /dev/null for the block (native libraries' prints)."""
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 2)
            yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def check_video(video: Path | None) -> None:
    """Refuse a video file whose kind cannot be written, before anything runs.

    Parameters
    ----------
    video : Path or None
        The ``--video`` file.

    Raises
    ------
    ValueError
        A suffix other than .webm, .mp4 or .avi (one line, with the choices).
    """
    if video is not None and video.suffix.lower() not in _CODECS:
        raise ValueError(
            f"--video {video}: expected a .webm (plays in browsers), .mp4 or .avi file"
        )


class FrameWriter:
    """A :data:`FrameSink` that writes annotated frames to PNG files and/or a video.

    Parameters
    ----------
    folder : Path, optional
        Folder for ``frame_0000.png``, ``frame_0001.png``, ... (created).
    video : Path, optional
        Video file: ``.mp4`` (codec mp4v) or ``.avi`` (MJPG).
    fps : float
        Frame rate of the video (the control rate plays it in real time).

    Raises
    ------
    ValueError
        An unsupported video suffix, or a video OpenCV cannot open for writing.
    """

    def __init__(
        self, folder: Path | None = None, video: Path | None = None, fps: float = 10.0
    ) -> None:
        check_video(video)
        if folder is not None:
            folder.mkdir(parents=True, exist_ok=True)
        self.folder, self.video, self.fps = folder, video, fps
        self._writer: cv2.VideoWriter | None = None
        self.count = 0

    def __call__(self, step: int, image: NDArray[np.uint8]) -> None:
        """Write one frame.

        Parameters
        ----------
        step : int
            Control step of the frame; names the PNG file ``frame_{step:04d}.png``.
        image : ndarray of uint8, shape (height, width, 3)
            Annotated BGR image; the first one fixes the video's frame size.

        Raises
        ------
        ValueError
            If the video file cannot be opened for writing.
        """
        if self.folder is not None:
            cv2.imwrite(str(self.folder / f"frame_{step:04d}.png"), image)
        if self.video is not None:
            if self._writer is None:
                cv: Any = cv2  # the stubs lack VideoWriter_fourcc
                fourcc = cv.VideoWriter_fourcc(*_CODECS[self.video.suffix.lower()])
                h, w = image.shape[:2]
                # OpenCV's FFmpeg backend prints that WebM has no tag for VP9 (it
                # writes VP9 in WebM all the same) straight to the stderr file
                # descriptor: silence that descriptor while the writer opens.
                with _stderr_silenced():
                    self._writer = cv2.VideoWriter(
                        str(self.video), fourcc, self.fps, (w, h)
                    )
                if not self._writer.isOpened():
                    raise ValueError(f"--video {self.video}: cannot open for writing")
            self._writer.write(image)
        self.count += 1

    def close(self) -> None:
        """Finish the video file."""
        if self._writer is not None:
            self._writer.release()
            self._writer = None
