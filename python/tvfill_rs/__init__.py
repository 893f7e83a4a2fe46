"""tvfill_rs: find and fill holes in raw 3-D point clouds by tensor voting.

The core (neighbour search, eigen-decomposition, tensor votes) runs in Rust, in parallel,
in float64; this package is its typed Python face. Lengths are in model units; errors are
best read in multiples of the cloud's spacing ``d`` (see :func:`spacing`).
"""

from importlib.metadata import PackageNotFoundError, version

from . import distributed, outofcore
from .attributes import filled_cloud, new_point_attributes
from .boundary import Boundary, detect_boundary
from .cloud import Cloud, knn, spacing
from .curves import FeatureCurve, reconstruct_features
from .errors import FileFormatError, InvalidInputError, InvalidParameterError, TvfillError
from .features import Features, detect_features
from .fill import HoleFill, fill_hole
from .holes import Detection, Hole, detect_holes, detection_field, find_holes
from .io import PointCloud, from_open3d, from_trimesh, read, to_open3d, to_trimesh, write
from .outofcore import fill_file_streamed
from .pipeline import FilledHole, FillResult, fill_holes
from .scans import FillOptions, fill_file
from .voting import DEFAULT_SIGMA_PER_SPACING, VOTE_REACH, TensorField, eigh3, vote, vote_at

try:
    __version__ = version("tvfill-rs")
except PackageNotFoundError:  # running from a source tree without installing
    __version__ = "0.0.0"

__all__ = [
    "DEFAULT_SIGMA_PER_SPACING",
    "VOTE_REACH",
    "Boundary",
    "Cloud",
    "Detection",
    "FeatureCurve",
    "FileFormatError",
    "Features",
    "FillOptions",
    "FillResult",
    "FilledHole",
    "Hole",
    "HoleFill",
    "InvalidInputError",
    "InvalidParameterError",
    "detect_boundary",
    "distributed",
    "detect_features",
    "detect_holes",
    "detection_field",
    "fill_file",
    "fill_file_streamed",
    "fill_hole",
    "fill_holes",
    "filled_cloud",
    "find_holes",
    "from_open3d",
    "from_trimesh",
    "PointCloud",
    "TensorField",
    "TvfillError",
    "eigh3",
    "knn",
    "new_point_attributes",
    "outofcore",
    "read",
    "reconstruct_features",
    "spacing",
    "to_open3d",
    "to_trimesh",
    "vote",
    "vote_at",
    "write",
    "__version__",
]
