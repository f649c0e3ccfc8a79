"""What rebuilds the Deep-Track network, without torch: the names of its outputs, their units and
``ModelConfig``, which every checkpoint carries. The network (``model/``) is built from it; the
training config and the presets read it, so the CLI can parse options without importing torch.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from deeptrack_cli.configs.loader import config_from_dict

CLASS_LOGITS = "class_logits"  # (N, K): one logit per velocity class
VELOCITY = "velocity"  # (N, 2): the target's [v, w], scaled by VELOCITY_SCALE
POSE = "pose"  # (N, 3): the target's [distance, bearing, heading] in the second frame, scaled by POSE_SCALE
VISIBLE_LOGIT = "visible_logit"  # (N,): the target is in the second frame
# (N, FREE_RANGE_BINS): how far the floor is free in each bin of the second frame's field of view,
# left to right, divided by FREE_RANGE_SCALE (envs/free_range.py)
FREE_RANGE = "free_range"
FREE_RANGE_BINS = 12  # 5 degrees each at the camera's 60
FREE_RANGE_SCALE = 3.0  # m, also the farthest range read: beyond it the floor is as free as the follower needs
HEAD_SIZES = {VELOCITY: 2, POSE: 3, VISIBLE_LOGIT: 1, FREE_RANGE: FREE_RANGE_BINS}  # besides the class head
# The regression heads answer in these units (m/s, rad/s; m, rad, rad), so every target is of order 1.
VELOCITY_SCALE = (0.25, 0.15)
POSE_SCALE = (1.0, 0.25, 0.5)

FULL_ROWS = (0.0, 1.0)  # the whole frame
# With ``window_coords`` the window's RGB is followed by these two channels: each pixel's x and y in
# the frame, as fractions of its width and height times 255 (model/window.py)
COORD_CHANNELS = (3, 4)


@dataclass(frozen=True)
class WindowSpec:
    """How both frames of a pair are cut before they are resized (model/window.py).

    ``fraction``: the window's side as a fraction of the frame's height (0: no window, the band of
    rows resized); ``fit``: its side at least this many times the target's height; ``coords``: each
    pixel's place in the frame as two more channels; ``context``: the whole band's RGB beside it;
    ``per_frame``: each frame cut by a window placed around the target in that frame, instead of
    both by the one placed from I1 (needs ``coords``, the only thing that then says where each
    window was).
    """

    fraction: float = 0.0
    context: bool = False
    coords: bool = False
    fit: float = 0.0
    per_frame: bool = False

    @property
    def channels(self) -> int:
        """Channels of each image cut this way: RGB, [x, y] of the window's pixels in the frame where
        ``coords``, then the whole band's RGB where ``context`` (both need a window)."""
        if not self.fraction:
            return 3
        return 3 + (len(COORD_CHANNELS) if self.coords else 0) + (3 if self.context else 0)


NO_WINDOW = WindowSpec()


# The target hint (``ModelConfig.target_hint``): where the follower expects the target, given to
# the network as (N, HINT_SIZE) [distance m, bearing rad (positive left), known 0 or 1]; the
# branches see it as one more channel, a band of columns this wide (one standard deviation) at the bearing.
HINT_SIZE = 3
HINT_SPREAD_DEG = 4.0


@dataclass(frozen=True)
class ModelConfig:
    """Everything that rebuilds the network; stored in every checkpoint as a plain dict."""

    input_size: int  # square input side in px (the paper: 472)
    num_classes: int  # rows of the dataset's class table
    branch_channels: tuple[int, int, int] = (32, 64, 64)  # the three convs of a branch
    merge_channels: int = 128  # the three convs of stage two
    fc_hidden: tuple[int, int] = (512, 128)  # the first two fully connected layers
    merge_batchnorm: bool = False  # the paper puts batch norm in stage one only
    dropout: float = 0.5  # before each hidden fully connected layer
    # The outputs: the paper's class head alone, or any of CLASS_LOGITS, VELOCITY, POSE, VISIBLE_LOGIT, FREE_RANGE
    heads: tuple[str, ...] = (CLASS_LOGITS,)
    own_velocity_input: bool = False  # the follower's own [v, w] between the frames joins the first FC layer
    # of every convolution: 'relu', or 'scaled_tanh', the paper's 1.7159 tanh(2x/3) (its section 2.2)
    activation: str = "relu"
    # the band of frame rows the network sees, as fractions of the height from the top; the band
    # is resized to input_size x input_size (the paper: the whole frame)
    input_rows: tuple[float, float] = FULL_ROWS
    # a square window cut from both frames around the target in I1 (model/window.py), its side a
    # fraction of the frame's height, resized to input_size; 0: no window, the band of rows resized
    window: float = 0.0
    window_context: bool = False  # with a window: the whole band too, stacked as three more channels
    # with a window: two more channels per frame, where in the frame each of the window's pixels
    # lies (x and y as fractions, model/window.py), so the network knows the window's place and size
    window_coords: bool = False
    # with a window: its side at least this many times the target's height in I1 (0: the fixed side
    # alone), so that a near target's step stays inside it while a far one is seen closer
    window_fit: float = 0.0
    # with a window and its coordinates: each frame cut by a window placed around the target in that
    # frame (I2's own), so a far target is seen close in both however far it moved between them
    window_per_frame: bool = False
    # the follower's expectation of where the target is (the filter's prediction) as an input: a band
    # of columns at its bearing beside each frame's channels, and [distance, bearing, known] at the
    # first FC layer (model/network.py), so that among look-alikes the network reads the one expected
    target_hint: bool = False
    hint_hfov_deg: float = 60.0  # the camera's horizontal field of view, that puts a bearing on its column

    @property
    def channels(self) -> int:
        """Channels of each image the network takes (model/window.py): RGB, then with a window its
        frame coordinates (two) and the whole band's RGB, where asked for."""
        return self.window_spec.channels

    @property
    def window_spec(self) -> WindowSpec:
        """The window's fields as one value, as model/window.py and decoded pairs take it."""
        return WindowSpec(self.window, self.window_context, self.window_coords, self.window_fit,
                          self.window_per_frame)

    @property
    def view(self) -> tuple:
        """What of each frame the network takes: (size, rows, window spec), as decoded pairs name it
        (``train.pairs``)."""
        return self.input_size, tuple(self.input_rows), self.window_spec

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> ModelConfig:
        return config_from_dict(cls, data, "model_config")
