"""Table and plot of extraction cost against the vertex count, from the output of
`cargo run --release --example extract_stages -- MODEL REPEATS MESH...`.

    python benches/extraction_growth.py benches/extraction_growth/stages.txt benches/extraction_growth/growth.png

Prints a markdown table (the min over the repeats of each stage, seconds) and the fitted
exponent of the end-to-end time, t ~ n^a, between the smallest and the largest mesh.
"""

import math
import re
import sys


def parse(path):
    shapes, cur = [], None
    for line in open(path):
        m = re.match(r"(\S+): (\d+) vertices, (\d+) repeats", line)
        if m:
            cur = {"name": m.group(1).rsplit("/", 1)[-1].removesuffix(".ply"), "n": int(m.group(2)), "t": {}}
            shapes.append(cur)
            continue
        m = re.match(r"\s+(.+?)\s+min\s+([\d.]+) s\s+median\s+([\d.]+) s", line)
        if m and cur is not None:
            cur["t"][m.group(1)] = (float(m.group(2)), float(m.group(3)))
    return shapes


def main(src, png):
    shapes = sorted(parse(src), key=lambda s: s["n"])
    stages = [k for k in shapes[0]["t"] if k not in ("sum of stages",)]
    print("| shape | vertices | " + " | ".join(stages) + " |")
    print("|---|---:|" + "---:|" * len(stages))
    for s in shapes:
        print(f"| {s['name']} | {s['n']} | " + " | ".join(f"{s['t'][k][0]:.2f}" for k in stages) + " |")
    a, b = shapes[0], shapes[-1]
    e2e = "extract (end to end)"
    slope = math.log(b["t"][e2e][0] / a["t"][e2e][0]) / math.log(b["n"] / a["n"])
    print(f"\nend to end: t ~ n^{slope:.2f} from {a['n']} to {b['n']} vertices")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 5))
    ns = [s["n"] for s in shapes]
    for k in stages:
        if k == "read + clean" or k == "AGD":
            continue
        ax.plot(ns, [s["t"][k][0] for s in shapes], marker="o", lw=2.5 if k == e2e else 1, label=k)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("vertices")
    ax.set_ylabel("seconds (min of repeats)")
    ax.set_title(f"libldf extraction cost vs mesh size (2 threads; end to end ~ n^{slope:.2f})")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.savefig(png, dpi=110, bbox_inches="tight")
    print(f"wrote {png}")


if __name__ == "__main__":
    main(*sys.argv[1:3])
