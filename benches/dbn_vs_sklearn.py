"""DBN training speed: libldf's RBM against scikit-learn's BernoulliRBM on the same data,
and both against the machine's f32 GEMM peak measured in the same run.

Run through benches/run_dbn_vs_sklearn.sh (it builds the Rust side and the venv).
Prints every figure and a summary; never fails on a time.
"""
import os
import re
import subprocess
import sys
import tempfile
import time

import numpy as np
import sklearn
from sklearn.neural_network import BernoulliRBM
from threadpoolctl import threadpool_info

BENCH = os.environ.get("LDF_DBN_BENCH", "target/release/examples/dbn_bench")
ROWS = int(os.environ.get("ROWS", 20000))
COLS = 5050
HIDDEN = 1000
BATCH = 100
EPOCHS = int(os.environ.get("EPOCHS", 5))
# scikit-learn takes minutes per epoch here: time fewer of its epochs (each does the
# same work), on the same float32 data and, once, on float64 (its own default dtype).
SK_EPOCHS = int(os.environ.get("SK_EPOCHS", 2))
SK64_EPOCHS = int(os.environ.get("SK64_EPOCHS", 1))
DBN_ROWS = int(os.environ.get("DBN_ROWS", 80000))
# Two epochs per layer: the second one's time is free of set-up and propagation.
DBN_EPOCHS = int(os.environ.get("DBN_EPOCHS", 2))
SEED = 2014


def write_data(path, rows, cols, seed):
    """Rows of [0, 1] values, LGA-BoF-like: 10% non-zero, uniform where non-zero."""
    rng = np.random.default_rng(seed)
    with open(path, "wb") as f:
        for start in range(0, rows, 4000):
            n = min(4000, rows - start)
            u = rng.random((n, cols), dtype=np.float32)
            x = np.where(u < 0.1, rng.random((n, cols), dtype=np.float32), np.float32(0))
            x.astype("<f4").tofile(f)


def read_data(path, rows, cols):
    return np.fromfile(path, dtype="<f4").reshape(rows, cols)


def numpy_peak():
    n = 2048
    rng = np.random.default_rng(0)
    a = rng.random((n, n), dtype=np.float32)
    b = rng.random((n, n), dtype=np.float32)
    a @ b
    best = float("inf")
    for _ in range(5):
        t = time.perf_counter()
        a @ b
        best = min(best, time.perf_counter() - t)
    return 2 * n**3 / best / 1e9


def run(args):
    print("$", " ".join(args), flush=True)
    out = subprocess.run(args, check=True, capture_output=True, text=True).stdout
    print(out, end="", flush=True)
    return out


def our_epochs(out, layer):
    return [float(m.group(1)) for m in
            re.finditer(rf"^epoch layer={layer} epoch=\d+ seconds=([0-9.]+)", out, re.M)]


def steady(times):
    """Mean epoch time, leaving out the first epoch (it includes set-up) when there are more."""
    return sum(times[1:]) / len(times[1:]) if len(times) > 1 else times[0]


def main():
    blas = [(i.get("internal_api"), i.get("num_threads")) for i in threadpool_info()]
    print(f"numpy {np.__version__}, scikit-learn {sklearn.__version__}, BLAS {blas}")
    print(f"cores {os.cpu_count()}, load average before: {os.getloadavg()}")
    ours_threads = os.environ.get("RAYON_NUM_THREADS", "rayon default (one per core)")
    with tempfile.TemporaryDirectory() as tmp:
        data = os.path.join(tmp, "rbm.f32")
        write_data(data, ROWS, COLS, SEED)

        np_peak = numpy_peak()
        print(f"numpy_peak_gflops {np_peak:.1f}")
        faer_peak = float(re.search(r"faer_peak_gflops ([0-9.]+)", run([BENCH, "peak"])).group(1))

        out = run([BENCH, "rbm", data, str(ROWS), str(COLS), str(HIDDEN), str(EPOCHS), str(BATCH)])
        ours = our_epochs(out, 0)
        ours_epoch = steady(ours)
        ours_best = min(ours[1:] or ours)
        ours_gflops = 10 * ROWS * COLS * HIDDEN / ours_epoch / 1e9
        # The peaks again, right after: on a shared machine the load moves in minutes.
        np_peak2 = numpy_peak()
        print(f"numpy_peak_gflops {np_peak2:.1f} (after)")
        faer_peak2 = float(re.search(r"faer_peak_gflops ([0-9.]+)", run([BENCH, "peak"])).group(1))
        np_peak, faer_peak = max(np_peak, np_peak2), max(faer_peak, faer_peak2)

        x = read_data(data, ROWS, COLS)
        sk = {}
        for dtype, epochs in ((np.float32, SK_EPOCHS), (np.float64, SK64_EPOCHS)):
            if epochs == 0:
                continue
            xd = x.astype(dtype)
            rbm = BernoulliRBM(n_components=HIDDEN, learning_rate=0.1, batch_size=BATCH,
                               n_iter=epochs, random_state=0, verbose=0)
            t = time.perf_counter()
            rbm.fit(xd)
            total = time.perf_counter() - t
            sk[np.dtype(dtype).name] = (total / epochs, epochs)
            print(f"sklearn_fit_seconds {total:.2f} over {epochs} epochs "
                  f"(data {xd.dtype}, components {rbm.components_.dtype})", flush=True)
            del xd, rbm
        del x

        if DBN_ROWS > 0:
            dbn_data = os.path.join(tmp, "dbn.f32")
            write_data(dbn_data, DBN_ROWS, COLS, SEED + 1)
            out = run([BENCH, "dbn", dbn_data, str(DBN_ROWS), str(COLS), "1000,800,400",
                       str(DBN_EPOCHS), str(BATCH)])
            layer_epochs = [our_epochs(out, l) for l in range(3)]
            dbn_total = float(re.search(r"dbn_total_seconds ([0-9.]+)", out).group(1))

    peak = max(np_peak, faer_peak)
    print()
    print("=== summary ===")
    print(f"RBM {COLS} -> {HIDDEN}, {ROWS} rows, batch {BATCH}:")
    print(f"  libldf      {ours_epoch:8.2f} s/epoch (mean of epochs 2..{EPOCHS}; epoch 1 {ours[0]:.2f} s "
          f"with set-up; best {ours_best:.2f} s), threads: {ours_threads}")
    for name, (sk_epoch, epochs) in sk.items():
        print(f"  sklearn     {sk_epoch:8.2f} s/epoch on {name} data (total fit / {epochs} "
              f"epoch(s)), BLAS threads: {[b[1] for b in blas]}; libldf "
              f"{sk_epoch / ours_epoch:.2f}x faster (target >= 5x)")
    print(f"  libldf      {ours_gflops:8.1f} GFLOP/s (10 b v h flops per batch: v0 W, h W', v1 W, "
          f"and the stacked gradient)")
    print(f"  best epoch  {10 * ROWS * COLS * HIDDEN / ours_best / 1e9:8.1f} GFLOP/s")
    print(f"  peak        numpy 2048^3 {np_peak:.1f} GFLOP/s, faer 2048^3 {faer_peak:.1f} GFLOP/s "
          f"(the better of before and after)")
    print(f"  efficiency  {100 * ours_gflops / peak:8.1f}% of the higher peak (target >= 70%); "
          f"{100 * ours_gflops / np_peak:.1f}% of numpy's, {100 * ours_gflops / faer_peak:.1f}% of faer's")
    if DBN_ROWS > 0:
        print(f"DBN 5050-1000-800-400, {DBN_ROWS} rows, batch {BATCH}, {DBN_EPOCHS} epoch(s) "
              f"per layer:")
        for l, t in enumerate(layer_epochs):
            print(f"  layer {l}   {steady(t):8.2f} s/epoch")
        print(f"  total       {dbn_total:8.2f} s (training of every layer and the propagation "
              f"between them)")
    print(f"load average after: {os.getloadavg()}")


if __name__ == "__main__":
    sys.exit(main())
