"""Throughput of ldf.batch: shapes per minute with 1 and 2 local Dask workers (1 libldf
thread each) on the first N shapes of SCAPE and of TOSCA, each run into a fresh output
folder. Prints a markdown table; the machine's load average before and after each run.

    python batch_bench.py MODEL DATA_DIR [N_SCAPE] [N_TOSCA]
"""

import os
import sys
import tempfile
from pathlib import Path

from ldf import batch


def main(model, data, n_scape=8, n_tosca=6):
    sets = {
        "SCAPE": sorted((Path(data) / "scape" / "meshes").glob("*.ply"))[: int(n_scape)],
        "TOSCA": sorted((Path(data) / "tosca" / "meshes").glob("*.ply"))[: int(n_tosca)],
    }
    rows = []
    for name, paths in sets.items():
        for workers in (1, 2):
            load0 = os.getloadavg()[0]
            with tempfile.TemporaryDirectory() as out:
                s = batch.extract_folder(model, paths, out, workers=workers, progress=False)
            load1 = os.getloadavg()[0]
            per = sorted(s.shape_seconds)
            rows.append((name, len(paths), workers, s.seconds, s.shapes_per_minute,
                         per[len(per) // 2] if per else float("nan"), len(s.failed), load0, load1))
            print(rows[-1], flush=True)
    print("| set | shapes | workers | wall s | shapes/min | median s/shape (in worker) | failed | load before/after |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r[0]} | {r[1]} | {r[2]} | {r[3]:.1f} | {r[4]:.1f} | {r[5]:.2f} | {r[6]} | {r[7]:.1f} / {r[8]:.1f} |")


if __name__ == "__main__":
    main(*sys.argv[1:])
