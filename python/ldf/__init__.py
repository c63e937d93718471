"""libldf from Python: local deep features (Bu et al. 2014) on triangle meshes.

The same Rust core as the C ABI (``ldf._ldf`` is PyO3 over the ``ldf`` crate):

>>> import ldf
>>> model = ldf.Model.load("model.ldf")
>>> a, b = ldf.Mesh.read("a.ply"), ldf.Mesh.read("b.ply")
>>> fa, fb = model.extract(a), model.extract(b)
>>> m = ldf.match(fa, fb)          # m.source_vertices[i] on a -> m.target_vertices[i] on b
>>> d = ldf.match_dense(a, fa, b, fb)  # d.target[v]: the image on b of every vertex v of a

Every computation releases the GIL and runs on libldf's thread pool
(:func:`set_num_threads`); long calls take ``progress=`` (a callable receiving the
fraction done, or a tqdm bar) and are cancelled by an exception raised in it, by it
returning ``False``, or by Ctrl-C. Errors are :class:`LdfError` subclasses with the
library's message and ``status``. Batch extraction over folders, on Dask:
:mod:`ldf.batch`.
"""

from ._ldf import (
    LEFT_OUT,
    DenseMap,
    Features,
    Matches,
    Mesh,
    Model,
    Recognizer,
    match,
    match_collection,
    match_collection_dense,
    match_dense,
    num_threads,
    set_num_threads,
    symmetry,
    version,
)
from .errors import *  # noqa: F401,F403
from .errors import __all__ as _errors

__version__ = "0.1.0"

__all__ = [
    "LEFT_OUT",
    "DenseMap",
    "Features",
    "Matches",
    "Mesh",
    "Model",
    "Recognizer",
    "match",
    "match_collection",
    "match_collection_dense",
    "match_dense",
    "num_threads",
    "set_num_threads",
    "symmetry",
    "version",
] + list(_errors)
