"""Type stubs for graspsim: validate robotic grasps in simulation (see the README's Python
section for a walk through)."""

import pathlib
from os import PathLike
from typing import Any, Callable, Dict, Iterator, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

_Path = Union[str, PathLike]
RectangleLike = Union["Rectangle", Sequence[float]]
WorldGrasp = Union[Dict[str, float], Sequence[float]]
Detector = Callable[["Frame"], Sequence[RectangleLike]]

class Error(ValueError):
    """What graspsim refused or could not do, with its message (the file, the scene, the field)."""

class Rectangle:
    """A grasp rectangle in image pixels: centre (x, y), angle (degrees, anticlockwise in the
    image, which is anticlockwise about world +z), jaw size h and opening w, and a score."""

    x: float
    y: float
    angle_deg: float
    h: float
    w: float
    score: Optional[float]
    def __init__(
        self, x: float, y: float, angle_deg: float, h: float, w: float, score: Optional[float] = None
    ) -> None: ...
    def to_tuple(self) -> Tuple[float, float, float, float, float, Optional[float]]: ...

class Frame:
    """One view of a settled scene. Each array is copied once, on first use."""

    @property
    def rgb(self) -> npt.NDArray[np.uint8]:
        """H × W × 3 uint8."""
    @property
    def depth(self) -> npt.NDArray[np.float32]:
        """H × W float32, metres from the camera plane; 0 where nothing was hit."""
    @property
    def camera(self) -> Dict[str, Any]:
        """projection ("orthographic" | "pinhole"), width_px, height_px, m_per_px, center_m,
        height_m, tilt_deg, K (3 × 3 for a pinhole, else None), position, orientation_xyzw."""
    @property
    def width(self) -> int: ...
    @property
    def height(self) -> int: ...
    @property
    def max_opening_px(self) -> float:
        """The gripper's stroke in pixels: no built-in detector opens wider."""
    def rectangle_to_world(self, rect: RectangleLike) -> Dict[str, float]:
        """The world grasp of a rectangle: x_m, y_m, yaw_deg, opening_m."""
    def write(self, dir: _Path) -> None:
        """rgb.png, depth.png, mask.png and camera.json into dir, as `graspsim render`."""

class Outcome:
    """What a trial found. With samples, p_success and its Wilson 95 % interval."""

    success: bool
    reason: str
    closing_width_m: float
    peak_grip_force_n: float
    peak_squeeze_force_n: float
    slip_mm: float
    lift_m: float
    object: Optional[str]
    fault: Optional[str]
    p_success: Optional[float]
    p_success_ci95: Optional[Tuple[float, float]]
    samples: int
    held: int
    failures: Dict[str, int]
    grasp: Dict[str, float]
    def to_dict(self) -> Dict[str, Any]: ...
    def __bool__(self) -> bool: ...

class Scene:
    """A scene of a suite, settled."""

    @property
    def name(self) -> str: ...
    @property
    def index(self) -> int: ...
    @property
    def objects(self) -> List[str]: ...
    @property
    def settle_report(self) -> Dict[str, Any]: ...
    def render(self) -> Frame: ...
    def try_grasp(
        self,
        grasp: Optional[Union[RectangleLike, WorldGrasp]] = None,
        gripper: Optional[_Path] = None,
        samples: int = 1,
        uncertainty: Optional[str] = None,
        robust_threshold: Optional[float] = None,
        *,
        pose: Optional[Union[npt.ArrayLike, Sequence[Sequence[float]], Sequence[float]]] = None,
        opening: Optional[float] = None,
        convention: Optional[str] = None,
    ) -> Outcome:
        """One grasp on a fresh copy of the settled scene; with samples > 1 also under
        uncertainty (none | calibrated | typical | harsh). A world grasp is a dict x_m, y_m,
        yaw_deg, opening_m[, fingertip_z_m] (any other key, 6-DoF ones included, raises
        graspsim.Error) or 4 numbers; one off the table raises, one wider than the hand opens
        is tried at its widest and `to_dict()["note"]` says so. A grasp from any direction is
        `pose=` (a 4 × 4, or x, y, z, qx, qy, qz, qw) with `opening=` (m) in `convention`'s
        terms (graspsim, acronym, contact-graspnet, graspgen-franka, graspgen-robotiq-2f-140,
        graspnet; docs/grasp-frames.md)."""

class Suite:
    """A suite of scenes read from its TOML file."""

    def __init__(self, path: _Path) -> None: ...
    def __len__(self) -> int: ...
    @property
    def name(self) -> str: ...
    @property
    def path(self) -> "pathlib.Path": ...
    @property
    def scene_names(self) -> List[str]: ...
    @property
    def seed(self) -> int: ...
    def settle(self, scene: Union[int, str], gripper: Optional[_Path] = None) -> Scene: ...

class Recording:
    """The trials of a graspsim MCAP, each a dict with its scene's camera image as `image`."""

    def __init__(self, path: _Path) -> None: ...
    def __len__(self) -> int: ...
    def __getitem__(self, index: int) -> Dict[str, Any]: ...
    def __iter__(self) -> Iterator[Dict[str, Any]]: ...
    @property
    def scenes(self) -> List[str]: ...
    @property
    def metadata(self) -> Dict[str, Dict[str, str]]: ...
    @property
    def complete(self) -> bool: ...

def detect(
    frame: Frame,
    detector: str = "pso-cnn",
    model: Optional[_Path] = None,
    top_k: int = 1,
    seed: int = 0,
) -> List[Rectangle]:
    """Rectangles by a built-in detector (pso-cnn, grid-cnn, antipodal, random, external:CMD)."""

def run(
    suite: Union[Suite, _Path],
    detector: Union[str, Detector, None] = None,
    top_k: int = 1,
    jobs: Optional[int] = None,
    out: Optional[_Path] = None,
    record: bool = True,
    seed: int = 0,
    baseline: Union[Dict[str, Any], _Path, None] = None,
    model: Optional[_Path] = None,
    gripper: Optional[_Path] = None,
    samples: Optional[int] = None,
    uncertainty: Optional[str] = None,
    robust_threshold: Optional[float] = None,
    shard: Optional[str] = None,
    clear: bool = False,
    max_failures: int = 2,
    detector_timeout_s: float = 30.0,
    progress: bool = True,
) -> Dict[str, Any]:
    """`graspsim run` from Python: the report (report.json's keys); outputs in `out`
    (default logs/run). `detector` defaults to pso-cnn."""

def merge(
    reports: Sequence[Union[Dict[str, Any], _Path]], out: Optional[_Path] = None
) -> Dict[str, Any]:
    """Shards' reports into one, by `graspsim merge`'s rules."""

def trials(
    batch: Union[_Path, List[Dict[str, Any]]],
    suite: Union[Suite, _Path, None] = None,
    gripper: Optional[_Path] = None,
    jobs: Optional[int] = None,
    samples: Optional[int] = None,
    uncertainty: Optional[str] = None,
    robust_threshold: Optional[float] = None,
) -> List[Dict[str, Any]]:
    """`graspsim trials` from Python: one dict per grasp, in input order."""

def without_timings(report: Any, ignore: Sequence[str] = ("detector",)) -> Any:
    """A report less its timings, command line, output paths and shard: equal runs compare equal."""
