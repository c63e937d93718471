"""Batch extraction: features for every mesh of a folder (or a list), one safetensors
file per shape, on a Dask cluster.

    python -m ldf.batch MODEL INPUT_DIR OUTPUT_DIR [--workers N] [--scheduler ADDRESS]

Each output ``<stem>.safetensors`` holds the tensors ``features`` (n, dim) float32,
``vertices`` (n,) uint32 (the feature points in the file's vertex numbering),
``distances`` (n, n) float64, ``positions`` and ``normals`` (n, 3) float64, and the
metadata ``diameter``, ``model_id``, ``kind``, ``source``, ``input_vertices`` and
``ldf_version``: what :func:`ldf.match` and :func:`ldf.symmetry` need (:func:`load`
turns a file back into :class:`ldf.Features`).

**Resumable**: a shape whose output exists is skipped; an output is written under a
temporary name in the output folder and renamed when complete, so a batch killed at any
point leaves only whole files (and temporaries the next run overwrites).

**Failures** (a file the library refuses, an unreadable one) are reported in the
summary and skipped; they never stop the batch.

**Dask**: a ``distributed.LocalCluster`` of ``workers`` processes by default, or the
scheduler at ``scheduler`` (``tcp://host:8786``) for a cluster beyond one machine.
The model's bytes go to each worker once (a worker plugin) and are loaded there once;
tasks carry only paths. Inputs and outputs are paths every worker must reach (a shared
file system). See docs/cluster.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from pathlib import Path
from typing import Iterable, List, Optional, Sequence, Union

import numpy as np
from distributed import WorkerPlugin

import ldf

MESH_SUFFIXES = (".ply", ".off", ".obj")
_PLUGIN_NAME = "ldf-model"


@dataclasses.dataclass
class Failure:
    """A shape the batch could not extract: its input path, the exception's class name,
    the library status (or None) and the message."""

    path: str
    error: str
    status: Optional[int]
    message: str


@dataclasses.dataclass
class Summary:
    """What a batch did."""

    extracted: List[str] = dataclasses.field(default_factory=list)
    skipped: List[str] = dataclasses.field(default_factory=list)
    failed: List[Failure] = dataclasses.field(default_factory=list)
    seconds: float = 0.0
    #: Per extracted shape, the seconds its worker spent (reading, extracting, writing).
    shape_seconds: List[float] = dataclasses.field(default_factory=list)

    @property
    def shapes_per_minute(self) -> float:
        return 60.0 * len(self.extracted) / self.seconds if self.seconds > 0 else 0.0

    def report(self) -> str:
        lines = [
            f"{len(self.extracted)} extracted, {len(self.skipped)} already done, "
            f"{len(self.failed)} failed in {self.seconds:.1f} s "
            f"({self.shapes_per_minute:.1f} shapes/min)"
        ]
        for f in self.failed:
            status = f" (status {f.status})" if f.status is not None else ""
            lines.append(f"  FAILED {f.path}: {f.error}{status}: {f.message}")
        return "\n".join(lines)


def output_path(mesh_path: Union[str, Path], output_dir: Union[str, Path]) -> Path:
    """The output file of a mesh: ``<output_dir>/<stem>.safetensors``."""
    return Path(output_dir) / (Path(mesh_path).stem + ".safetensors")


def list_meshes(inputs: Union[str, Path, Sequence[Union[str, Path]]]) -> List[Path]:
    """The meshes of a folder (sorted, by suffix), or the paths of a list."""
    if isinstance(inputs, (str, os.PathLike)):
        p = Path(inputs)
        if p.is_dir():
            return sorted(q for q in p.iterdir() if q.suffix.lower() in MESH_SUFFIXES)
        return [p]
    return [Path(q) for q in inputs]


def is_done(path: Path) -> bool:
    """Whether ``path`` is a complete output file (its header and tensors readable)."""
    if not path.is_file():
        return False
    try:
        from safetensors import safe_open

        with safe_open(str(path), framework="numpy") as f:
            return "features" in f.keys()
    except Exception:
        return False


def save(features: "ldf.Features", path: Union[str, Path], source: str = "", input_vertices: int = 0) -> None:
    """Writes ``features`` to ``path`` atomically (a temporary name, then a rename)."""
    from safetensors.numpy import save_file

    path = Path(path)
    tensors = {
        "features": np.ascontiguousarray(features.data),
        "vertices": np.ascontiguousarray(features.vertices),
    }
    if features.has_geometry:
        tensors["distances"] = np.ascontiguousarray(features.distances)
        tensors["positions"] = np.ascontiguousarray(features.positions)
        tensors["normals"] = np.ascontiguousarray(features.normals)
    meta = {
        "diameter": repr(float(features.diameter)),
        "model_id": str(features.model_id),
        "kind": features.kind,
        "source": source,
        "input_vertices": str(input_vertices),
        "ldf_version": str(ldf.version()),
    }
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    save_file(tensors, str(tmp), metadata=meta)
    os.replace(tmp, path)


def load(path: Union[str, Path]) -> "ldf.Features":
    """An output file back as :class:`ldf.Features` (without the spectral basis)."""
    from safetensors import safe_open

    with safe_open(str(path), framework="numpy") as f:
        meta = f.metadata() or {}
        get = lambda k: f.get_tensor(k) if k in f.keys() else None  # noqa: E731
        return ldf.Features.from_arrays(
            get("features"),
            get("vertices"),
            distances=get("distances"),
            diameter=float(meta.get("diameter", "0")),
            positions=get("positions"),
            normals=get("normals"),
            model_id=int(meta.get("model_id", "0")),
            kind=meta.get("kind", "unknown"),
        )


# ------------------------------------------------------------------------------------
# The per-shape task and the model each worker loads once.

_MODELS: dict = {}


def _model(key: str, data: Optional[bytes] = None) -> "ldf.Model":
    """The model of ``key`` in this process, loaded once (from ``data`` or the path)."""
    m = _MODELS.get(key)
    if m is None:
        m = ldf.Model.from_bytes(data) if data is not None else ldf.Model.load(key)
        _MODELS[key] = m
    return m


class ModelPlugin(WorkerPlugin):
    """A Dask worker plugin: on each worker, loads the model from its bytes once and
    sets the worker's libldf thread count."""

    name = _PLUGIN_NAME

    def __init__(self, key: str, data: bytes, threads: int):
        self.key, self.data, self.threads = key, data, threads

    def setup(self, worker=None):
        ldf.set_num_threads(self.threads)
        _model(self.key, self.data)

    def teardown(self, worker=None):
        _MODELS.pop(self.key, None)


def extract_one(model_key: str, mesh_path: str, out_path: str, geometry: bool = True) -> dict:
    """Extracts one shape with the worker's model and writes its file. Never raises for
    a refused mesh: returns ``{"path", "ok", "seconds", ...}``."""
    t = time.perf_counter()
    try:
        model = _model(model_key)
        mesh = ldf.Mesh.read(mesh_path)
        f = model.extract(mesh, geometry=geometry)
        save(f, out_path, source=str(mesh_path), input_vertices=mesh.input_vertex_count)
        return {"path": mesh_path, "ok": True, "seconds": time.perf_counter() - t}
    except Exception as e:  # reported in the summary, never stops the batch
        return {
            "path": mesh_path,
            "ok": False,
            "seconds": time.perf_counter() - t,
            "error": type(e).__name__,
            "status": getattr(e, "status", None),
            "message": str(e),
        }


def extract_folder(
    model: Union[str, Path],
    inputs: Union[str, Path, Sequence[Union[str, Path]]],
    output_dir: Union[str, Path],
    *,
    scheduler: Optional[str] = None,
    client=None,
    workers: int = 1,
    threads_per_worker: int = 1,
    geometry: bool = True,
    progress: bool = True,
) -> Summary:
    """Extracts features for every mesh of ``inputs`` (a folder or a list of paths) into
    ``output_dir``, one safetensors file per shape, skipping shapes already done.

    Runs on ``client`` if given, else on the Dask scheduler at ``scheduler``, else on a
    new ``LocalCluster`` of ``workers`` processes; each worker runs one shape at a time
    with ``threads_per_worker`` libldf threads. ``progress``: a tqdm bar on stderr.
    Returns a :class:`Summary` (failures listed, not raised).
    """
    from dask.distributed import Client, LocalCluster, as_completed

    t0 = time.perf_counter()
    output_dir = Path(output_dir)
    output_dir.mkdir(parents=True, exist_ok=True)
    summary = Summary()
    todo = []
    for p in list_meshes(inputs):
        out = output_path(p, output_dir)
        if is_done(out):
            summary.skipped.append(str(p))
        else:
            todo.append((str(p), str(out)))
    if not todo:
        summary.seconds = time.perf_counter() - t0
        return summary
    model_key = str(Path(model).resolve())
    data = Path(model).read_bytes()
    ldf.Model.from_bytes(data)  # refuse a bad model here, not once per worker
    cluster = None
    own_client = client is None
    if client is None:
        if scheduler is None:
            cluster = LocalCluster(
                n_workers=workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
            )
            client = Client(cluster)
        else:
            client = Client(scheduler)
    try:
        client.register_plugin(ModelPlugin(model_key, data, threads_per_worker), name=_PLUGIN_NAME)
        futures = [
            client.submit(extract_one, model_key, p, o, geometry, key=f"ldf-extract-{Path(p).name}-{i}", pure=False)
            for i, (p, o) in enumerate(todo)
        ]
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=len(futures), unit="shape", desc="ldf.batch", file=sys.stderr)
        for fut in as_completed(futures):
            r = fut.result()
            if r["ok"]:
                summary.extracted.append(r["path"])
                summary.shape_seconds.append(r["seconds"])
            else:
                summary.failed.append(Failure(r["path"], r["error"], r["status"], r["message"]))
            if bar is not None:
                bar.update(1)
                if summary.failed:
                    bar.set_postfix(failed=len(summary.failed))
        if bar is not None:
            bar.close()
    finally:
        if own_client:
            client.close()
        if cluster is not None:
            cluster.close()
    summary.seconds = time.perf_counter() - t0
    return summary


def main(argv: Optional[Iterable[str]] = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m ldf.batch",
        description="Extract local deep features for every mesh of a folder (resumable), on Dask.",
    )
    ap.add_argument("model", help="a trained model file (.ldf)")
    ap.add_argument("input", help="a folder of .ply/.off/.obj meshes, or a text file listing mesh paths (--list)")
    ap.add_argument("output", help="the output folder (one <stem>.safetensors per shape)")
    ap.add_argument("--list", action="store_true", help="INPUT is a text file with one mesh path per line")
    ap.add_argument("--scheduler", help="a Dask scheduler address (default: a local cluster)")
    ap.add_argument("--workers", type=int, default=1, help="local cluster worker processes (default 1)")
    ap.add_argument("--threads-per-worker", type=int, default=1, help="libldf threads per worker (default 1)")
    ap.add_argument("--no-geometry", action="store_true", help="features only (no distances, positions, normals)")
    ap.add_argument("--no-progress", action="store_true")
    ap.add_argument("--json", help="also write the summary as JSON here")
    a = ap.parse_args(list(argv) if argv is not None else None)
    inputs = [l.strip() for l in Path(a.input).read_text().splitlines() if l.strip()] if a.list else a.input
    s = extract_folder(
        a.model,
        inputs,
        a.output,
        scheduler=a.scheduler,
        workers=a.workers,
        threads_per_worker=a.threads_per_worker,
        geometry=not a.no_geometry,
        progress=not a.no_progress,
    )
    print(s.report())
    if a.json:
        Path(a.json).write_text(json.dumps(dataclasses.asdict(s) | {"shapes_per_minute": s.shapes_per_minute}, indent=1))
    return 1 if s.failed else 0


if __name__ == "__main__":
    sys.exit(main())
