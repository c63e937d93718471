"""Type stubs of the extension module ``ldf._ldf`` (see the docstrings in the module)."""

from os import PathLike
from typing import Any, Callable, Literal, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

_Progress = Union[Callable[[float], Optional[bool]], Any, None]
_Path = Union[str, "PathLike[str]"]
_Kind = Literal["ldf", "lgabof", "sihks"]
_Method = Literal["raw", "mutual", "spectral"]

class Mesh:
    """A validated, cleaned, immutable triangle mesh (per-vertex outputs in the
    caller's numbering, NaN where cleaning left a vertex out)."""

    def __init__(self, vertices: npt.ArrayLike, faces: npt.ArrayLike) -> None:
        """``vertices`` (n, 3) float32/float64, ``faces`` (m, 3) integers; any order or
        strides (copied)."""
    @staticmethod
    def read(path: _Path) -> "Mesh":
        """An OFF, PLY or OBJ file, in the file's vertex numbering."""
    @property
    def vertex_count(self) -> int: ...
    @property
    def triangle_count(self) -> int: ...
    @property
    def input_vertex_count(self) -> int: ...
    @property
    def input_triangle_count(self) -> int: ...
    @property
    def report(self) -> dict[str, Union[int, bool]]:
        """What cleaning did and the working mesh's topology."""
    @property
    def vertex_status(self) -> npt.NDArray[np.uint8]:
        """Per input vertex: 0 kept, 1 unreferenced, 2 on a dropped component."""
    @property
    def triangle_status(self) -> npt.NDArray[np.uint8]:
        """Per input triangle: 0 kept, 1 repeated index, 2 zero area, 3 duplicate,
        4 dropped component."""
    @property
    def to_input(self) -> npt.NDArray[np.uint32]:
        """Per working vertex, its id in the caller's numbering."""
    @property
    def positions(self) -> npt.NDArray[np.float64]: ...
    @property
    def triangles(self) -> npt.NDArray[np.uint32]: ...
    @property
    def area(self) -> float: ...
    def geodesic(self, sources: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """Heat-method distance to the nearest source, per input vertex."""
    def sihks(self, k: int = 100, progress: _Progress = None) -> npt.NDArray[np.float64]:
        """SI-HKS (input_vertex_count, 6) on ``k`` eigenpairs."""
    def agd(self, samples: int = 400, seed: int = 0, progress: _Progress = None) -> npt.NDArray[np.float64]:
        """Average geodesic distance (area-weighted mean 1), per input vertex."""

class Features:
    """Features of a mesh's feature points; arrays are read-only views."""

    @staticmethod
    def from_arrays(
        data: npt.ArrayLike,
        vertices: npt.ArrayLike,
        distances: Optional[npt.ArrayLike] = None,
        diameter: float = 0.0,
        positions: Optional[npt.ArrayLike] = None,
        normals: Optional[npt.ArrayLike] = None,
        model_id: int = 0,
        kind: Union[_Kind, Literal["unknown"]] = "unknown",
    ) -> "Features": ...
    def __len__(self) -> int: ...
    @property
    def dim(self) -> int: ...
    @property
    def kind(self) -> str: ...
    @property
    def model_id(self) -> int: ...
    @property
    def has_geometry(self) -> bool: ...
    @property
    def has_basis(self) -> bool: ...
    @property
    def data(self) -> npt.NDArray[np.float32]:
        """(n, dim) float32."""
    @property
    def vertices(self) -> npt.NDArray[np.uint32]:
        """The points in the caller's vertex numbering."""
    @property
    def working_vertices(self) -> npt.NDArray[np.uint32]: ...
    @property
    def distances(self) -> npt.NDArray[np.float64]:
        """(n, n) geodesic distances between the points ((0, 0) without geometry)."""
    @property
    def diameter(self) -> float: ...
    @property
    def positions(self) -> npt.NDArray[np.float64]: ...
    @property
    def normals(self) -> npt.NDArray[np.float64]: ...

class Model:
    """A trained model: codebook and network."""

    @staticmethod
    def load(path: _Path) -> "Model": ...
    @staticmethod
    def from_bytes(data: bytes) -> "Model": ...
    def save(self, path: _Path) -> None: ...
    @staticmethod
    def train(
        meshes: Sequence[Mesh],
        *,
        words: Optional[int] = None,
        samples: Optional[int] = None,
        seed: Optional[int] = None,
        hidden: Optional[Sequence[int]] = None,
        epochs: Optional[int] = None,
        progress: _Progress = None,
    ) -> "Model": ...
    def extract(
        self,
        mesh: Mesh,
        points: Optional[npt.ArrayLike] = None,
        *,
        kind: _Kind = "ldf",
        geometry: bool = True,
        basis: bool = False,
        progress: _Progress = None,
    ) -> Features: ...
    @property
    def feature_dim(self) -> int: ...
    @property
    def samples(self) -> int: ...
    @property
    def words(self) -> int: ...
    @property
    def id(self) -> int: ...

class Matches:
    """Correspondences: feature row ``source[i]`` of the first shape to ``target[i]``
    of the second; the same points as caller vertex ids in ``*_vertices``."""

    def __len__(self) -> int: ...
    @property
    def source(self) -> npt.NDArray[np.uint32]: ...
    @property
    def target(self) -> npt.NDArray[np.uint32]: ...
    @property
    def confidence(self) -> npt.NDArray[np.float64]: ...
    @property
    def source_vertices(self) -> npt.NDArray[np.uint32]: ...
    @property
    def target_vertices(self) -> npt.NDArray[np.uint32]: ...

def match(
    a: Features, b: Features, *, method: _Method = "raw", orient: bool = True, zoomout: bool = False
) -> Matches: ...
def symmetry(features: Features, exclusion: float = 0.08) -> Matches: ...
def match_collection(
    features: Sequence[Features],
    pairs: Optional[Sequence[Tuple[int, int]]] = None,
    *,
    method: _Method = "raw",
    orient: bool = True,
    zoomout: bool = False,
    tolerance: float = 0.08,
    rounds: int = 8,
    vote_rounds: int = 1,
    progress: _Progress = None,
) -> list[Matches]: ...
LEFT_OUT: int
"""A vertex the library dropped while cleaning has this image (2^32 - 1)."""

class DenseMap:
    """Every vertex of mesh ``a`` (caller numbering) to a vertex of mesh ``b``."""

    def __len__(self) -> int: ...
    @property
    def target(self) -> npt.NDArray[np.uint32]: ...
    @property
    def confidence(self) -> npt.NDArray[np.float64]: ...
    @property
    def corners(self) -> npt.NDArray[np.uint32]: ...
    @property
    def weights(self) -> npt.NDArray[np.float64]: ...
    @property
    def seeds(self) -> int: ...
    @property
    def functional_map(self) -> npt.NDArray[np.float64]: ...

def match_dense(
    mesh_a: Mesh,
    features_a: Features,
    mesh_b: Mesh,
    features_b: Features,
    *,
    method: _Method = "raw",
    orient: bool = True,
    k_start: Optional[int] = None,
    k_end: Optional[int] = None,
    samples: Optional[int] = None,
    barycentric: bool = False,
    laplacian: Literal["cotan", "intrinsic_delaunay"] = "cotan",
    progress: _Progress = None,
) -> DenseMap: ...

def match_collection_dense(
    meshes: Sequence[Mesh],
    features: Sequence[Features],
    pairs: Optional[Sequence[Tuple[int, int]]] = None,
    *,
    tolerance: float = 0.08,
    vote_rounds: int = 1,
    progress: _Progress = None,
) -> Tuple[list[DenseMap], list[int]]: ...

class Recognizer:
    """Shape classes from local features: a bag of feature words and a classifier."""

    @staticmethod
    def train(
        features: Sequence[Features],
        labels: Sequence[int],
        classes: Sequence[str],
        *,
        words: Optional[int] = None,
        classifier: Literal["logistic", "nearest"] = "logistic",
        seed: Optional[int] = None,
        progress: _Progress = None,
    ) -> "Recognizer": ...
    @staticmethod
    def load(path: _Path) -> "Recognizer": ...
    @staticmethod
    def from_bytes(data: bytes) -> "Recognizer": ...
    def save(self, path: _Path) -> None: ...
    def classify(self, features: Features) -> Tuple[int, npt.NDArray[np.float64]]: ...
    def descriptor(self, features: Features) -> npt.NDArray[np.float64]: ...
    def distance(self, a: npt.ArrayLike, b: npt.ArrayLike) -> float: ...
    @property
    def classes(self) -> list[str]: ...
    @property
    def words(self) -> int: ...
    @property
    def classifier(self) -> str: ...
    @property
    def metric(self) -> str: ...

def set_num_threads(n: int) -> None: ...
def num_threads() -> int: ...
def version() -> int: ...
def _status_codes() -> dict[str, int]: ...
