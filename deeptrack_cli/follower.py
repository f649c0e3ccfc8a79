"""The follower as a library a robot can call: frames in, (v, w) out, on the perceive -> track -> plan pipeline.

    from deeptrack_cli import Follower
    follower = Follower.load("models/follower.pt")      # or models/detector.pt
    v, w = follower.act(rgb_frame, t, own_velocity=(v_now, w_now))

``Follower.load`` takes either checkpoint kind. A follower checkpoint (`deeptrack train --data
<continuous dataset>`) is read by its pair network (pair_perception.py: the newest frame and the
one ``gap`` seconds before it give the target's place, the OpenCV detector the other robots it
sees, its free-range head the free floor); a robot detector's (`deeptrack train --preset
detector`) by the detector (detector_perception.py: every robot and the free floor). Either way
the record goes through the one pipeline (pipeline.py) the simulator's ``follower`` and
``detector-follower`` policies run: the tracker of every robot in the follower's odometry frame,
carried by the ``own_velocity`` the robot reports, and the expert's planner on a map of its own
free-floor scans. No simulator is involved. Until the perceiver has the frames it needs it answers
a stop; while the target has no track it turns on the spot to look for it.

The switches of ``load`` are the ablations of the docs (docs/worlds.md): ``feed_forward=False``
drops the target's velocity from the law; ``filtered=False`` takes each robot to be the sighting
nearest where it was last seen, standing still (no motion model: tracking/nearest.py);
``associate=False`` opens the tracker's gate, so the target's track takes any robot's reading;
``avoid=False`` plans on open floor, whatever the scans show.

``act`` is total: a call either answers a finite (v, w) or raises a ``ValueError`` naming what
is wrong, and a refused call leaves the follower exactly as it was (frames, tracks, map, time).
It takes

- ``frame``: a numpy uint8 array (H, W, 3), RGB, 0..255, at least 2x2 pixels. Float frames are
  refused, not guessed at: a frame in 0..1 would be read as black, one in 0..255 would lose its
  fractions; convert with ``(frame * 255).round().astype(np.uint8)`` (or without the ``* 255``).
- ``t``: a finite real number of seconds, later than the previous call's. A time that repeats or
  goes backwards is refused; a new episode (a replayed bag restarting its clock) starts with
  ``reset()``.
- ``own_velocity``: two finite numbers [v m/s, w rad/s], within ``OWN_VELOCITY_LIMIT``.
- ``free_range`` (optional): a scan of this frame from elsewhere (a laser's, or the simulator's
  truth), one range in m per bin of the perceiver's free-floor scan, left to right, taken in place
  of the perceiver's own.
"""

from __future__ import annotations

import hashlib
import math
import time
from collections import deque
from pathlib import Path

import numpy as np

from deeptrack_cli.configs.network import FREE_RANGE_BINS, FREE_RANGE_SCALE, POSE, VELOCITY, VISIBLE_LOGIT
from deeptrack_cli.configs.pipeline import stored_pipeline
from deeptrack_cli.configs.sim import CameraConfig
from deeptrack_cli.configs.track import FOLLOWER_V_RANGE, FOLLOWER_W_MAX
from deeptrack_cli.detector_perception import DetectorPerceiver
from deeptrack_cli.envs.free_range import bin_bearings
from deeptrack_cli.envs.limits import FollowerLimits
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.follower_inputs import (
    checked_free_range,
    checked_own_velocity,
    checked_rgb,
    checked_standoff,
    checked_time,
)
from deeptrack_cli.model.checkpoint import DETECTOR_KIND, checkpoint_kind, load_checkpoint, model_from_checkpoint
from deeptrack_cli.model.detector_checkpoint import load_detector
from deeptrack_cli.model.inference import PairPredictor
from deeptrack_cli.pair_perception import PairPerceiver
from deeptrack_cli.pipeline import Ablation, Answer, Pipeline, target_hint
from deeptrack_cli.planning.config import NETWORK_PLANNER
from deeptrack_cli.tracking.config import NETWORK_TRACKER, TargetChoice, TrackerConfig
from deeptrack_cli.tracking.tracker import Tracker

NEEDED = (POSE, VELOCITY, VISIBLE_LOGIT)
DISTANCE_BAND = 0.75  # share of the standoff the distance may stray (the loss rule the planner keeps clear of)
LOST_SECONDS = 2.0  # s out of view the planner treats as losing the target
LIMITS = FollowerLimits(*FOLLOWER_V_RANGE, FOLLOWER_W_MAX)


def load_pair_network(path: str | Path) -> tuple[PairPredictor, float, CameraConfig | None]:
    """The pair network in follower checkpoint ``path`` (`deeptrack train --data <continuous dataset>`), the gap
    in seconds between the two frames it reads and the camera they were taken with (None where the checkpoint
    does not say: its reading alone)."""
    checkpoint = load_checkpoint(path)  # every field checked there (model/checkpoint.py)
    heads = tuple(checkpoint.get("model_config", {}).get("heads", ()))
    missing = [head for head in NEEDED if head not in heads]
    if checkpoint.get("kind") != "follower" or missing:
        raise UserInputError(f"{path} is not a follower checkpoint (it has no {', '.join(missing) or 'follower'} "
                             "head); train one with `deeptrack train --data <continuous dataset>`")
    camera_hz = float(checkpoint["collect_config"]["continuous"]["camera_hz"])
    camera = checkpoint["collect_config"].get("sim", {}).get("camera")
    return (PairPredictor(model_from_checkpoint(checkpoint)), int(checkpoint["gap_ticks"]) / camera_hz,
            None if camera is None else CameraConfig(**camera))


def network_hint(perceiver, tracker: Tracker, parts: Ablation) -> np.ndarray | None:
    """What a network that takes a target hint is told of the target (``pipeline.target_hint``; zeros without
    association: it is told nothing of which robot it follows); None for a perceiver that takes none."""
    if not perceiver.takes_hint:
        return None
    return target_hint(tracker) if parts.associate else np.zeros(3, np.float32)


def pair_network_pipeline(predictor: PairPredictor, gap_seconds: float, camera: CameraConfig | None,
                          parts: Ablation, tracker: TrackerConfig = NETWORK_TRACKER,
                          planner=NETWORK_PLANNER, view: CameraConfig | None = None,
                          limits: FollowerLimits = LIMITS) -> tuple[PairPerceiver, Pipeline]:
    """The pair network's perceiver and its pipeline: the network's spread in the tracker, the planner's law first
    and the law's feedback on the network's own reading. ``camera``: the OpenCV detector's (None: the network's
    reading alone); ``view``: the follower's camera for the pipeline (by default ``camera``, else the default
    camera)."""
    view = view or camera or CameraConfig()
    bearings = bin_bearings(view.hfov_deg, FREE_RANGE_BINS)
    perceiver = PairPerceiver(predictor, gap_seconds, camera, bearings)
    pipeline = Pipeline(limits, view, FREE_RANGE_SCALE, FREE_RANGE_BINS, planner, tracker, parts, law_on_sighting=True)
    return perceiver, pipeline


class Follower:
    """A perceiver (a pair network or a robot detector), the tracker of every robot and the planner (the module's
    text)."""

    def __init__(self, perceiver: PairPerceiver | DetectorPerceiver, pipeline: Pipeline,
                 standoff: float | None = None, parts: Ablation = Ablation()):
        self.perceiver, self.pipeline, self.parts = perceiver, pipeline, parts
        self.standoff = checked_standoff(standoff)  # None: keep the distance the target's track is first at
        self.reset()

    @classmethod
    def load(cls, path: str | Path, standoff: float | None = None, feed_forward: bool = True,
             filtered: bool = True, associate: bool = True, avoid: bool = True) -> Follower:
        """The follower on the checkpoint at ``path``: a follower checkpoint's pair network, or a robot detector's
        (with the planner's and the tracker's settings it keeps). The switches are the ablations (the module's
        text). The detector reads frames as the checkpoint's camera (field of view) took them."""
        if not isinstance(path, str | Path):
            raise ValueError(f"path must be a checkpoint file's name (str or Path), got {type(path).__name__}")
        standoff = checked_standoff(standoff)
        parts = Ablation(feed_forward, filtered, associate, avoid)
        if checkpoint_kind(path) == DETECTOR_KIND:
            model, payload = load_detector(path)
            planner, tracker = stored_pipeline(payload, str(path))
            config = model.config
            camera = CameraConfig(width=config.width, height=config.height, hfov_deg=config.hfov_deg)
            pipeline = Pipeline(LIMITS, camera, config.free_floor_scale, config.free_floor_bins, planner, tracker,
                                parts)
            return cls(DetectorPerceiver(model, pipeline.bearings, tracker.low_score), pipeline, standoff, parts)
        return cls.on_pair_network(*load_pair_network(path), standoff, parts)

    @classmethod
    def on_pair_network(cls, predictor: PairPredictor, gap_seconds: float, camera: CameraConfig | None = None,
                        standoff: float | None = None, parts: Ablation = Ablation()) -> Follower:
        """The follower on a pair network that reads frames ``gap_seconds`` apart (``load_pair_network``);
        ``camera``: the one the frames come from, for the OpenCV detector's sightings (None: none)."""
        return cls(*pair_network_pipeline(predictor, gap_seconds, camera, parts), standoff, parts)

    def reset(self, target: TargetChoice | None = None) -> None:
        """Forget the frames, every track, the map and the time (a new episode); ``target`` picks the robot to
        follow: a bearing, or a box in px of the detector's frame (``size``: frames of another size are resized to
        it first). By default the robot nearest the image's centre (the pair network's: the robot it reads)."""
        if target is not None:
            if not isinstance(target, TargetChoice):
                raise ValueError(f"target must be a TargetChoice (a box or a bearing), got {type(target).__name__}")
            size = self.size
            if target.box is not None and size is None:
                raise ValueError("a pair network reads one robot, the one it was trained to follow: give no box "
                                 "(or a bearing), or load a robot detector's checkpoint")
            width, height = size or (self.pipeline.camera.width, self.pipeline.camera.height)
            target.check(width, height, self.pipeline.camera.hfov_deg)
        self.perceiver.reset()
        self.pipeline.reset(target)
        self.last_time: float | None = None  # s, the last frame's (a frame gathered before the first pair too)
        self.last_answer: Answer | None = None  # the pipeline's last (its aim and note, for a video)
        self.last_seconds = (0.0, 0.0)  # s the last call spent perceiving, and tracking and planning

    @property
    def tracker(self) -> Tracker:
        return self.pipeline.tracker

    @property
    def size(self) -> tuple[int, int] | None:
        """(width, height) px the perceiver reads frames at (None: any size, the pair network resizes them)."""
        return getattr(self.perceiver, "size", None)

    @property
    def network_seconds(self) -> float:
        """s spent in the pair network since the follower was made (0 for a detector: see ``last_seconds``)."""
        predictor = getattr(self.perceiver, "predictor", None)
        return 0.0 if predictor is None else predictor.seconds

    def act(self, frame: np.ndarray, t: float, own_velocity=(0.0, 0.0), free_range=None) -> tuple[float, float]:
        """(v, w) to send now for the RGB ``frame`` taken at ``t`` s, the robot driving ``own_velocity`` [v, w]
        since the previous frame; bad input raises ``ValueError`` and changes nothing (the module's text)."""
        frame = self.perceiver.checked(checked_rgb(frame))
        t = checked_time(t, self.last_time)
        own = checked_own_velocity(own_velocity)
        scan = None if free_range is None else checked_free_range(free_range, len(self.pipeline.bearings))
        saved = self._snapshot()
        try:
            v, w = self._step(frame, t, own, scan)
        except OverflowError:
            self._restore(saved)
            raise ValueError(f"t={t} is {t - (self.last_time or 0.0):.3g} s after the previous frame: too long a gap "
                             "to predict the robots over (numbers overflow); call reset() for a new episode") from None
        except BaseException:
            self._restore(saved)
            raise
        return v, w

    def _step(self, frame: np.ndarray, t: float, own: np.ndarray, scan: np.ndarray | None) -> tuple[float, float]:
        started = time.perf_counter()
        perception = self.perceiver.perceive(frame, t, own, network_hint(self.perceiver, self.tracker, self.parts),
                                             scan)
        perceived = time.perf_counter()
        self.last_time = t
        if perception is None:  # not yet the frames it was trained on: stand still
            self.last_answer, self.last_seconds = None, (perceived - started, 0.0)
            return 0.0, 0.0
        answer = self.pipeline.step(perception, own, self.standoff, DISTANCE_BAND, LOST_SECONDS)
        # float64 within the limits: a planner's float32 command at a limit may lie a rounding outside it
        v, w = (float(value) for value in self.pipeline.limits.clip(*(float(c) for c in answer.command)))
        if not (math.isfinite(v) and math.isfinite(w) and self._finite()):
            raise ValueError(f"the frame at t={t} led to non-finite figures (own_velocity {own.tolist()}); "
                             "nothing was changed: check the frames, the odometry and the clock")
        self.last_answer, self.last_seconds = answer, (perceived - started, time.perf_counter() - perceived)
        return v, w

    def _finite(self) -> bool:
        """No NaN or infinity in a track's state or the follower's own pose (the next answers would all be NaN)."""
        kept = [self.tracker.odometry.pose, *(track.state for track in self.tracker.all_tracks),
                *(track.covariance for track in self.tracker.all_tracks)]
        return all(bool(np.isfinite(values).all()) for values in kept)

    def _snapshot(self) -> tuple:
        return self.perceiver.snapshot(), self.pipeline.snapshot(), self.last_time, self.last_answer, \
            self.last_seconds

    def _restore(self, saved: tuple) -> None:
        perceived, piped, self.last_time, self.last_answer, self.last_seconds = saved
        self.perceiver.restore(perceived)
        self.pipeline.restore(piped)

    def state_digest(self) -> str:
        """A digest of the values of everything ``act`` changes (frames, tracks, map, plan, time): equal digests,
        equal states (for tests that a refused call changed nothing)."""
        perceived, piped, last_time, _, _ = self._snapshot()
        digest = hashlib.sha256()
        _digest_values(digest, (perceived, piped, last_time))
        return digest.hexdigest()


def _digest_values(digest, value) -> None:
    """Feed ``value``'s numbers, texts and arrays to ``digest``, through containers and objects' fields."""
    if isinstance(value, np.ndarray):
        digest.update(f"{value.dtype}{value.shape}".encode())
        digest.update(np.ascontiguousarray(value).tobytes())
    elif isinstance(value, tuple | list | deque):
        digest.update(f"[{len(value)}".encode())
        for item in value:
            _digest_values(digest, item)
    elif isinstance(value, dict):
        for key in sorted(value, key=str):
            digest.update(str(key).encode())
            _digest_values(digest, value[key])
    elif hasattr(value, "__dict__") and not isinstance(value, type):
        digest.update(type(value).__name__.encode())
        _digest_values(digest, vars(value))
    else:
        digest.update(repr(value).encode())
