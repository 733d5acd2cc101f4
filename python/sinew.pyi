"""sinew: facial performance capture onto an anatomically parameterised face.

Thin bindings over the libraries the `sinew` command line runs (docs/python.md). Lengths in
millimetres, angles in radians. Errors the CLI reports raise InputError with the same message.
"""
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

class InputError(ValueError):
    """Bad input, file or option; the message names the file or field (as `sinew: error: ...`)."""

def set_log_level(level: str) -> None:
    """debug, info, warning, error or silent."""

def set_progress(enabled: bool) -> None:
    """Progress lines on stderr for long calls (on by default)."""

class Puppet:
    """A trained face model M(theta, gamma) (`sinew train`'s output)."""

    name: str
    num_vertices: int
    num_strains: int
    num_pose_parameters: int  # 7
    muscles: List[str]  # gamma's order
    jaw_controls: List[str]  # theta[0:3]
    channels: List[str]  # solve curve channels: strains, jaw controls, eye angles
    neutral: npt.NDArray[np.float64]  # N x 3
    faces: npt.NDArray[np.int32]  # #F x 3
    face_mask: List[int]
    rest_theta: npt.NDArray[np.float64]  # 7
    content_hash: str
    @staticmethod
    def load(path: str) -> "Puppet": ...
    def evaluate(self, theta: npt.ArrayLike, gamma: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """theta (7) and gamma (S) -> N x 3; theta (F x 7) and gamma (F x S) -> F x N x 3 (mm)."""
    def theta_gamma(self, curves: "Curves", frame: int) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """(theta, gamma) of a frame number of solved curves."""

class MeshFitter:
    """fit-mesh's model of a puppet, built once (options as `sinew fit-mesh`'s)."""

    def __init__(
        self,
        puppet: Puppet,
        *,
        fit_vertices: int = ...,
        pose_vertices: int = ...,
        alternations: int = ...,
        ae_weight: float = ...,
        strain_bound_margin: float = ...,
        strain_iterations: int = ...,
        threads: int = ...,
    ) -> None: ...
    def fit(self, vertices: npt.ArrayLike, start: Union[None, str, Dict[str, Any]] = None) -> Dict[str, Any]:
        """The sinew.fit document as a dict, with theta (7) and gamma (S) arrays."""

def fit_mesh(
    puppet: Puppet, vertices: npt.ArrayLike, start: Union[None, str, Dict[str, Any]] = None, **options: Any
) -> Dict[str, Any]: ...
def solve(puppet: str, shot: str, out: str, **options: Any) -> Dict[str, Any]:
    """`sinew solve`: writes curves.json/.csv/.anim and solve_report.json into out; returns the report.

    Options are `sinew solve`'s with '_' for '-': markers, jaw_keys, write_meshes, window_index,
    baseline ('sinew' | 'facs'), threads, window, overlap, marker_filter, fill_gaps,
    solve_vertices, ae_weight, strain_bound_margin, strain_smoothness, strain_smoothness_noise,
    strain_ridge, strain_iterations, pose_only, jaw_acceleration, jaw_protrusion_acceleration,
    eye_acceleration, jaw_prior, eye_prior, pose_target_weight, strain_target_weight, strain_marker_weight, alternations, pupil_weight,
    teeth_weight, pose_iterations, resume, blend.
    """

class Tracks3d:
    fps: float
    first_frame: int
    markers: List[str]
    positions: npt.NDArray[np.float64]  # F x M x 3, NaN where missing
    residual: npt.NDArray[np.float64]  # F x M, < 0 where missing
    num_frames: int
    num_markers: int
    def __init__(
        self,
        markers: Sequence[str],
        positions: npt.ArrayLike,
        fps: float = 60.0,
        first_frame: int = 0,
        residual: Optional[npt.ArrayLike] = None,
    ) -> None: ...

def read_tracks3d(path: str, fps: float = 60.0) -> Tracks3d:
    """.c3d, .trc, .csv or .json (units converted to mm)."""

def write_tracks3d(path: str, tracks: Tracks3d) -> None: ...

class Tracks2d:
    camera: str
    fps: float
    first_frame: int
    markers: List[str]
    positions: npt.NDArray[np.float64]  # F x M x 2, NaN where missing
    weight: npt.NDArray[np.float64]  # F x M

def read_tracks2d(path: str, camera: str, fps: float = 60.0) -> Tracks2d: ...
def write_tracks2d(path: str, tracks: Tracks2d) -> None: ...

class Camera:
    name: str
    model: str  # pinhole, opencv, full_opencv, fisheye
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    distortion: List[float]
    rotation: npt.NDArray[np.float64]  # cam_from_rig, 3 x 3
    translation: npt.NDArray[np.float64]  # cam_from_rig, mm
    def __init__(self) -> None: ...
    def K(self) -> npt.NDArray[np.float64]: ...
    def project(self, points_in_rig: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """n x 3 (mm) -> n x 2 pixels; NaN behind the camera."""
    def check(self) -> None: ...

def read_calibration(path: str) -> List[Camera]: ...
def write_calibration(path: str, cameras: Sequence[Camera]) -> None: ...

class Curves:
    fps: float
    first_frame: int
    channels: List[str]
    values: npt.NDArray[np.float64]  # F x C
    provenance: Dict[str, Any]
    num_frames: int
    def __init__(
        self, channels: Sequence[str], values: npt.ArrayLike, fps: float = 60.0, first_frame: int = 0
    ) -> None: ...
    def channel(self, name: str) -> npt.NDArray[np.float64]: ...

def read_curves(path: str, fps: float = 60.0) -> Curves:
    """curves.json, .csv (at fps) or Maya .anim."""

def write_curves(path: str, curves: Curves) -> None: ...
def read_mesh(path: str) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.int32]]:
    """OBJ or PLY -> (vertices N x 3, faces #F x 3)."""

def write_mesh(path: str, vertices: npt.ArrayLike, faces: npt.ArrayLike) -> None: ...
