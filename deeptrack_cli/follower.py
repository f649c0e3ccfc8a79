"""The learned follower as a library a robot can call: frames in, (v, w) out.

    from deeptrack_cli import Follower
    follower = Follower.load("models/follower.pt")
    v, w = follower.act(rgb_frame, t, own_velocity=(v_now, w_now))

No simulator is involved: the follower keeps its own frame buffer, forms the pair its network
was trained on (the newest frame and the one ``gap`` seconds before it), reads the target's
pose and velocity, tracks the target's motion over time (control/target_filter.py: a
Kalman filter in the robot's odometry frame) and drives the same law as the simulator's expert
(control/law.py): feedback on the newest reading's distance and bearing,
feed-forward from the filter's velocity of the target. Until it has the frames it needs it answers a
stop; when it cannot see the target it turns on the spot towards the side the filter puts it.

With ``associate`` (the default) each reading must belong to the target it has been following
(control/association.py): the network's reading is taken only inside a gate around the
filter's prediction; else the robot the detector (vision/detection.py) finds nearest the
prediction inside the gate, a reading of position only; else it coasts on the prediction, and
after ``COAST_SECONDS`` without a reading it drops the track and searches as without
association. ``last_association`` keeps what was chosen, and from what, for the videos.

A network trained with a target hint (``train --target-hint``) is also told where the filter
predicts the target, so that of two look-alikes it reads the one it has been following; it is
told nothing while no track is kept, or without association.

With ``avoid`` (the default) and a network with a free-range head (or a scan passed to ``act``),
the law's command goes round what the camera shows (envs/avoidance.py): the scans' hits of
the last seconds, moved by the follower's own odometry, and the expert's look-ahead on them.

``act`` is total: a call either answers a finite (v, w) or raises a ``ValueError`` naming what
is wrong, and a refused call leaves the follower exactly as it was (frames, filter, time). It takes

- ``frame``: a numpy uint8 array (H, W, 3), RGB, 0..255, at least 2x2 pixels. Float frames are
  refused, not guessed at: a frame in 0..1 would be read as black, one in 0..255 would lose its
  fractions; convert with ``(frame * 255).round().astype(np.uint8)`` (or without the ``* 255``).
- ``t``: a finite real number of seconds, later than the previous call's. A time that repeats or
  goes backwards is refused; a new episode (a replayed bag restarting its clock) starts with
  ``reset()``.
- ``own_velocity``: two finite numbers [v m/s, w rad/s], within ``OWN_VELOCITY_LIMIT``.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from pathlib import Path

import numpy as np

from deeptrack_cli.configs.sim import MIN_IMAGE_HEIGHT, MIN_IMAGE_WIDTH, CameraConfig
from deeptrack_cli.configs.track import FOLLOWER_V_RANGE, FOLLOWER_W_MAX
from deeptrack_cli.control.association import (
    DETECTOR,
    NETWORK,
    Association,
    Candidate,
    GateNoise,
    Prediction,
    associate,
)
from deeptrack_cli.control.law import SEARCH_TURN, TargetEstimate, follow
from deeptrack_cli.control.target_filter import FilterNoise, TargetFilter
from deeptrack_cli.envs.avoidance import Surroundings
from deeptrack_cli.envs.free_range import bin_bearings
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.follower_inputs import (
    checked_free_range,
    checked_own_velocity,
    checked_rgb,
    checked_standoff,
    checked_time,
)
from deeptrack_cli.follower_state import FollowerReading, FollowerState
from deeptrack_cli.model.checkpoint import DETECTOR_KIND, checkpoint_kind, load_checkpoint, model_from_checkpoint
from deeptrack_cli.model.inference import PairPredictor
from deeptrack_cli.model.network import (
    FREE_RANGE_BINS,
    POSE,
    VELOCITY,
    VISIBLE_LOGIT,
)
from deeptrack_cli.pair_perception import PairPerceiver
from deeptrack_cli.pipeline_follower import PipelineFollower
from deeptrack_cli.vision.detection import Sighting, every_robot

NEEDED = (POSE, VELOCITY, VISIBLE_LOGIT)
MIN_FRAME_SIDE = 2  # px: a frame's band of rows and columns must survive the resize
# association (docs/worlds.md; set, not yet tuned: the shipped network's readings in the drawn
# rooms decide more than these): how long it drives on the prediction alone before it drops the
# track (shorter than the loss rule's 2 s out of view), and the spread the filter gives a
# detector's reading (its range is within 0.2 m from 1 to 4.5 m: vision/detection.py)
COAST_SECONDS = 1.5
DETECTOR_RANGE_M = 0.15
DETECTOR_BEARING_DEG = 2.0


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


class Follower:
    """A checkpoint trained on a continuous dataset, its frame buffer and the follower law."""

    def __init__(self, predictor: PairPredictor, gap_seconds: float, standoff: float | None = None,
                 feed_forward: bool = True, v_range: tuple[float, float] = FOLLOWER_V_RANGE,
                 w_max: float = FOLLOWER_W_MAX, filtered: bool = True, noise: FilterNoise = FilterNoise(),
                 associate: bool = True, camera: CameraConfig | None = None, gate: GateNoise = GateNoise(),
                 avoid: bool = True):
        self.predictor = predictor
        self.gap_seconds = gap_seconds
        self.standoff = standoff  # None: keep the distance the target is first seen at
        self.feed_forward = feed_forward
        self.filter = TargetFilter(noise) if filtered else None
        self.v_range, self.w_max = v_range, w_max
        # the gate needs the filter's prediction; without a camera the network's reading alone is gated
        self.associate = associate and self.filter is not None
        self.camera, self.gate = camera, gate
        # the way round what the camera shows: kept hits of the free-range scans, from the network's
        # free-range head or passed to ``act`` (envs/avoidance.py)
        hfov = camera.hfov_deg if camera is not None else CameraConfig().hfov_deg
        # its frame buffer and reading; the OpenCV detector's robots it finds itself, for the association
        self.perceiver = PairPerceiver(predictor, gap_seconds, None, bin_bearings(hfov, FREE_RANGE_BINS))
        self.surroundings = Surroundings(hfov, FREE_RANGE_BINS) if avoid else None
        self.reset()

    @classmethod
    def load(cls, path: str | Path, standoff: float | None = None, feed_forward: bool = True,
             filtered: bool = True, associate: bool = True, avoid: bool = True) -> Follower | PipelineFollower:
        """The follower in checkpoint ``path`` (made by `deeptrack train` on a continuous dataset); a robot
        detector's checkpoint (`deeptrack train --preset detector`, models/detector.pt) gives the pipeline
        follower on it (``pipeline_follower.py``: detector -> tracker -> planner; ``avoid=False`` plans on open
        floor, the other switches are the pair network's and must keep their defaults).

        ``feed_forward=False`` drops the target's velocity from the law; ``filtered=False`` drives
        each reading as it comes, without the Kalman filter over time (and so without association,
        which gates on the filter's prediction); ``associate=False`` takes every reading the
        network makes, of whichever robot; ``avoid=False`` drives the law straight at the target,
        whatever the free-range scans show. The detector reads frames as the checkpoint's camera
        (field of view, mounting height) took them.
        """
        if not isinstance(path, str | Path):
            raise ValueError(f"path must be a checkpoint file's name (str or Path), got {type(path).__name__}")
        standoff = checked_standoff(standoff)
        for name, value in (("feed_forward", feed_forward), ("filtered", filtered), ("associate", associate),
                            ("avoid", avoid)):
            if not isinstance(value, bool):
                raise ValueError(f"{name} must be True or False, got {value!r:.40}")
        if checkpoint_kind(path) == DETECTOR_KIND:
            if not (feed_forward and filtered and associate):
                raise ValueError("feed_forward, filtered and associate are the pair network's follower's; a robot "
                                 "detector's follower always tracks every robot: leave them True")
            return PipelineFollower.load(path, standoff, uses_map=avoid)
        predictor, gap_seconds, camera = load_pair_network(path)
        return cls(predictor, gap_seconds, standoff, feed_forward, filtered=filtered, associate=associate,
                   camera=camera, avoid=avoid)

    def reset(self) -> None:
        """Forget the frames and the target (a new episode)."""
        self.perceiver.reset()
        self.goal = self.standoff
        self.last_bearing = 0.0
        self.last_time: float | None = None
        self.reading: FollowerReading | None = None
        self.estimate: TargetEstimate | None = None  # what the law was last given
        self.last_association: Association | None = None  # the newest frame's, when it associated
        self.last_accepted: float | None = None  # s, when a reading was last taken for the target's
        self.own_now = np.zeros(2)  # the own velocity of the newest call
        self.scanned = False  # a free-range scan came with the newest frame
        if self.surroundings is not None:
            self.surroundings.reset()
        if self.filter:
            self.filter.reset()

    @property
    def network_seconds(self) -> float:
        return self.predictor.seconds

    @property
    def frames(self) -> deque:
        """The frames kept for the next pair: (t, the frame as the network takes it, own velocity)."""
        return self.perceiver.frames

    def act(self, frame: np.ndarray, t: float, own_velocity=(0.0, 0.0), free_range=None) -> tuple[float, float]:
        """(v, w) to send now, for the RGB ``frame`` (any size) taken at ``t`` seconds.

        ``own_velocity``: the [v, w] the robot drove since the previous frame (its odometry, or
        the command it was sent). ``free_range``: a free-range scan of this frame from elsewhere
        (``FREE_RANGE_BINS`` ranges in m, left to right: a laser's, or the simulator's truth),
        taken instead of the network's. Bad input raises ``ValueError`` and changes nothing (the
        module's text lists what is taken).
        """
        frame = self._checked_frame(frame)
        t = self._checked_time(t)
        own_now = checked_own_velocity(own_velocity)
        scan = None if free_range is None else checked_free_range(free_range)
        saved = FollowerState.of(self)
        try:
            answer = self._step(frame, t, own_now, scan)
            if not FollowerState.of(self).finite() or not all(map(math.isfinite, answer)):
                raise ValueError(f"the frame at t={t} led to non-finite figures (own_velocity {own_now.tolist()}); "
                                 "nothing was changed: check the odometry and the clock")
        except BaseException:
            saved.restore(self)
            raise
        return answer

    def _checked_frame(self, frame) -> np.ndarray:
        checked_rgb(frame)
        low, high = self.predictor.input_rows
        rows = round(high * frame.shape[0]) - round(low * frame.shape[0])
        if min(rows, frame.shape[1]) < MIN_FRAME_SIDE:
            raise ValueError(f"frame of shape {frame.shape} is too small (its band of rows {low}..{high} keeps "
                             f"{rows} rows); send the camera's frame, at least {MIN_FRAME_SIDE}x{MIN_FRAME_SIDE}")
        return frame

    def _checked_time(self, t) -> float:
        return checked_time(t, self.last_time)

    def _step(self, frame: np.ndarray, t: float, own_now: np.ndarray, scan: np.ndarray | None) -> tuple[float, float]:
        frame = np.ascontiguousarray(frame, dtype=np.uint8)
        if self.filter and self.last_time is not None:
            self.filter.predict(own_now, float(t) - self.last_time)
        if self.surroundings is not None and self.last_time is not None:
            self.surroundings.move(own_now, float(t) - self.last_time)
        self.last_time, self.own_now, self.scanned = float(t), own_now, False
        if self.surroundings is not None and scan is not None:
            self.surroundings.see(scan, t)
            self.scanned = True
        perception = self.perceiver.perceive(frame, t, own_now, self._expected(), scan)
        if perception is None:
            return 0.0, 0.0  # not yet the frames it was trained on: stand still
        if scan is None and perception.free_floor is not None and self.surroundings is not None:
            self.surroundings.see(perception.free_floor.ranges, t)  # the network's own free-range scan
            self.scanned = True
        read = self.perceiver.reading
        self.reading = FollowerReading(read.visible, TargetEstimate(read.distance, read.bearing, read.heading,
                                                                    read.speed), read.turn_rate)
        if self.associate and self.filter.started:
            return self._associated_command(self.reading, self._sightings(frame), t)
        return self._command(self.reading, t)

    def _expected(self) -> np.ndarray | None:
        """Where the target should be now, for a network that takes a target hint: the filter's
        prediction while it associates and has a track, else nothing expected (zeros)."""
        if not self.predictor.takes_hint:
            return None
        if not (self.associate and self.filter.started):
            return np.zeros(3, np.float32)
        distance, bearing, _ = self.filter.predicted_position()
        return np.array([distance, bearing, 1.0], np.float32)

    def _command(self, reading: FollowerReading, t: float) -> tuple[float, float]:
        """Every reading taken as the target's (the follower without association, and the start of a track)."""
        self.last_association = None
        if reading.visible < 0.5:
            if self.filter and self.filter.started:
                self.last_bearing = self.filter.estimate().bearing  # where the target should be now
            return 0.0, math.copysign(SEARCH_TURN, self.last_bearing)
        target = reading.target
        if self.filter:  # feedback on the newest reading, feed-forward from the filter's velocity
            self.filter.update(target, reading.turn_rate)
            moving = self.filter.estimate()
            target = TargetEstimate(target.distance, target.bearing, moving.heading, moving.speed)
        self.last_accepted = t
        return self._drive(target)

    def _associated_command(self, reading: FollowerReading, sightings: list[Sighting],
                            t: float) -> tuple[float, float]:
        """The reading that is the target's, or a coast on the prediction (the module's text)."""
        distance, bearing, covariance = self.filter.predicted_position()
        network = (Candidate(reading.target.distance, reading.target.bearing, NETWORK)
                   if reading.visible >= 0.5 else None)
        detections = [Candidate(s.distance, s.bearing, DETECTOR, s.box) for s in sightings]
        self.last_association = associate(Prediction(distance, bearing, covariance), network, detections, self.gate)
        chosen = self.last_association.chosen
        moving = self.filter.estimate()
        if chosen is not None and chosen.source == NETWORK:
            self.filter.update(reading.target, reading.turn_rate)
            moving = self.filter.estimate()
            target = TargetEstimate(chosen.distance, chosen.bearing, moving.heading, moving.speed)
        elif chosen is not None:
            self.filter.update_position(chosen.distance, chosen.bearing, DETECTOR_RANGE_M, DETECTOR_BEARING_DEG)
            moving = self.filter.estimate()
            target = TargetEstimate(chosen.distance, chosen.bearing, moving.heading, moving.speed)
        elif t - self.last_accepted <= COAST_SECONDS + 1e-9:
            target = moving  # nothing is the target's: drive on where it should be
        else:  # too long without a reading: drop the track and search as without association
            self.last_bearing = moving.bearing
            self.filter.reset()
            return 0.0, math.copysign(SEARCH_TURN, self.last_bearing)
        if chosen is not None:
            self.last_accepted = t
        return self._drive(target)

    def _drive(self, target: TargetEstimate) -> tuple[float, float]:
        self.estimate = target
        self.last_bearing = target.bearing
        if self.goal is None:
            self.goal = target.distance
        v, w = self._limited(*follow(target, self.goal, feed_forward=self.feed_forward))
        if self.scanned:  # the way round what the camera shows
            turn_rate = self.filter.turn_rate if self.filter and self.filter.started else self.reading.turn_rate
            out_of_view = self.last_time - (self.last_accepted if self.last_accepted is not None else self.last_time)
            v, w = self._limited(*self.surroundings.command((v, w), self.own_now, target, turn_rate, out_of_view,
                                                            self.w_max))
        return v, w

    def _limited(self, v: float, w: float) -> tuple[float, float]:
        return min(max(v, self.v_range[0]), self.v_range[1]), min(max(w, -self.w_max), self.w_max)

    def _sightings(self, frame: np.ndarray) -> list[Sighting]:
        """Every robot the detector finds in ``frame`` (none without a camera, or in a frame too small to read)."""
        height, width = frame.shape[:2]
        if self.camera is None or width < MIN_IMAGE_WIDTH or height < MIN_IMAGE_HEIGHT:
            return []
        return every_robot(frame, dataclasses.replace(self.camera, width=width, height=height))
