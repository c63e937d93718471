#!/usr/bin/env python3
"""libldf's heat-method geodesics vs potpourri3d's MeshHeatMethodDistanceSolver.

Run by hand (never part of the tests):

    benches/run_geodesic_vs_potpourri3d.sh [--meshes scape/mesh000 tosca/david0] [--sources 400]
        [--reps 3] [--exact 3] [--threads 1 2]

Per mesh (binary PLY under ../shared/data/<dataset>/meshes/), with the same sources on
both sides (caller indices i * n / sources):

- libldf: target/release/examples/geodesic_bench (a separate process, run once per
  thread count in --threads; RAYON_NUM_THREADS pins rayon's pool). It reports the
  operator build, the factorizations (HeatSolver::new), one source (`distance`), and
  all sources as blocked, parallel solves (`distances_from_each`).
- potpourri3d: MeshHeatMethodDistanceSolver(V, F, t_coef=1, use_robust=...) for
  use_robust False (the same discretization as libldf: cotangent L, lumped M,
  t = mean edge length^2) and True (its default: intrinsic Delaunay, mollification);
  one compute_distance call per source, single-threaded (Eigen).
- accuracy: pygeodesic's exact MMP (Kirsanov's code) for the first --exact sources of
  the list; per implementation the mean and max relative error |d - d*| / d* over the
  vertices farther than two mean edge lengths from the source, and the mean absolute
  error over the largest exact distance.

Times are the best of --reps (the machine is shared; the best is the least disturbed),
wall clock and process CPU time, in seconds. potpourri3d is single-threaded, so the
1-thread libldf row is the like-for-like one; CPU time is the fairer measure when other
work shares the machine.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from plyio import read_binary_ply  # noqa: E402
import potpourri3d as pp3d  # noqa: E402

try:
    import pygeodesic.geodesic as pygeodesic  # noqa: E402
except ImportError:  # accuracy then is reported as n/a
    pygeodesic = None

REPO = Path(__file__).resolve().parent.parent


def mean_edge_length(V, F):
    e = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    e = np.unique(np.sort(e, axis=1), axis=0)
    return float(np.linalg.norm(V[e[:, 0]] - V[e[:, 1]], axis=1).mean())


def errors(d, exact, cutoff):
    m = exact > cutoff
    rel = np.abs(d[m] - exact[m]) / exact[m]
    return rel.mean(), rel.max(), np.abs(d - exact).mean() / exact.max()


def run_ldf(binary, mesh_path, sources, reps, threads, dump, stride):
    env = dict(os.environ, RAYON_NUM_THREADS=str(threads))
    cmd = [str(binary), str(mesh_path), "--sources", str(sources), "--reps", str(reps),
           "--dump", str(dump), "--dump-stride", str(stride)]
    out = subprocess.run(cmd, env=env, check=True, capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", default=str(REPO.parent / "shared" / "data"))
    ap.add_argument("--meshes", nargs="+", default=["scape/mesh000", "tosca/david0"])
    ap.add_argument("--sources", type=int, default=400)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--exact", type=int, default=3, help="sources checked against exact geodesics (0: none)")
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--bin", default=None, help="geodesic_bench binary (default: <target>/release/examples)")
    args = ap.parse_args()

    target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    binary = Path(args.bin) if args.bin else target / "release" / "examples" / "geodesic_bench"
    if not binary.exists():
        sys.exit(f"{binary} not found: cargo build --release --example geodesic_bench")
    print(f"potpourri3d {getattr(pp3d, '__version__', '?')}, numpy {np.__version__}, "
          f"pygeodesic {'yes' if pygeodesic else 'not installed'}; best of {args.reps}; "
          f"{args.sources} sources; CPU threads available: {os.cpu_count()}")

    rows = []
    for name in args.meshes:
        dataset, shape = name.split("/")
        path = Path(args.data) / dataset / "meshes" / f"{shape}.ply"
        V, F = read_binary_ply(path)
        n = V.shape[0]
        h = mean_edge_length(V, F)
        sources = [i * n // args.sources for i in range(args.sources)]
        n_exact = min(args.exact, args.sources)
        stride = max(1, args.sources // max(n_exact, 1))
        exact_sources = sources[::stride][:n_exact]

        result = {"mesh": name, "n": n, "impl": {}}
        with tempfile.TemporaryDirectory() as tmp:
            for threads in args.threads:
                dump = Path(tmp) / f"ldf{threads}.f64"
                j = run_ldf(binary, path, args.sources, args.reps, threads, dump, stride)
                fields = np.fromfile(dump, dtype="<f8").reshape(-1, n)[:n_exact]
                result["impl"][f"libldf, {threads} thread{'s' if threads > 1 else ''}"] = {
                    "build": j["operators_s"] + j["factor_s"],
                    "one": j["one_source_s"],
                    "many": j["many_s"],
                    "many_cpu": j["many_cpu_s"],
                    "fields": fields,
                }
        for robust in (False, True):
            build = []
            for _ in range(args.reps):
                t0 = time.perf_counter()
                solver = pp3d.MeshHeatMethodDistanceSolver(V, F, t_coef=1.0, use_robust=robust)
                build.append(time.perf_counter() - t0)
            one = []
            for r in range(args.reps * 4):
                t0 = time.perf_counter()
                solver.compute_distance(sources[r % len(sources)])
                one.append(time.perf_counter() - t0)
            many, many_cpu = [], []
            for _ in range(args.reps):
                t0, c0 = time.perf_counter(), time.process_time()
                for s in sources:
                    solver.compute_distance(s)
                many.append(time.perf_counter() - t0)
                many_cpu.append(time.process_time() - c0)
            fields = np.stack([solver.compute_distance(s) for s in exact_sources]) if n_exact else None
            result["impl"][f"potpourri3d, use_robust={robust}"] = {
                "build": min(build), "one": min(one), "many": min(many), "many_cpu": min(many_cpu),
                "fields": fields,
            }
            del solver

        exact_s = []
        exact = []
        if pygeodesic is not None and n_exact:
            algo = pygeodesic.PyGeodesicAlgorithmExact(V, F.astype(np.int32))
            for s in exact_sources:
                t0 = time.perf_counter()
                d, _ = algo.geodesicDistances(np.array([s], dtype=np.int32))
                exact_s.append(time.perf_counter() - t0)
                exact.append(np.asarray(d, dtype=np.float64))
        for impl in result["impl"].values():
            if exact:
                errs = [errors(f, e, 2.0 * h) for f, e in zip(impl["fields"], exact)]
                impl["mean_rel"] = float(np.mean([e[0] for e in errs]))
                impl["max_rel"] = float(np.max([e[1] for e in errs]))
                impl["mean_abs_over_max"] = float(np.mean([e[2] for e in errs]))
        result["exact_s"] = float(np.mean(exact_s)) if exact_s else None
        rows.append(result)

    for r in rows:
        base = r["impl"]["potpourri3d, use_robust=False"]
        print()
        print(f"## {r['mesh']} ({r['n']} vertices; {args.sources} sources; exact MMP "
              + (f"{r['exact_s']:.2f} s per source, {args.exact} sources)" if r["exact_s"] else "not run)"))
        print()
        print("| implementation | build s | 1 source | all sources: wall s | per source | speed-up (wall) | CPU s | speed-up (CPU) | mean rel. err | max rel. err | mean abs err / max d |")
        print("|---|---|---|---|---|---|---|---|---|---|---|")
        for name, i in r["impl"].items():
            per = i["many"] / args.sources
            acc = (f"{i['mean_rel']:.4f} | {i['max_rel']:.4f} | {i['mean_abs_over_max']:.5f}"
                   if "mean_rel" in i else "n/a | n/a | n/a")
            cpu = (f"{i['many_cpu']:.3f} | {base['many_cpu'] / i['many_cpu']:.2f}x"
                   if i["many_cpu"] > 0 else "n/a | n/a")
            print(f"| {name} | {i['build']:.3f} | {i['one'] * 1e3:.2f} ms | {i['many']:.3f} | {per * 1e3:.3f} ms | "
                  f"{base['many'] / i['many']:.2f}x | {cpu} | {acc} |")
        print()
        print("speed-up: potpourri3d (use_robust=False) time / this row's time, all sources; "
              "CPU: process CPU time (all threads), robust to other load on the machine.")


if __name__ == "__main__":
    main()
