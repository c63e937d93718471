//! The GEMM shapes of one CD-1 batch (b = 100, 5050 x 1000) in different memory layouts
//! and block sizes, one thread, best of 15: the measurements behind the layout and block
//! sizes of `src/dbn/rbm.rs`.
//!
//!     RAYON_NUM_THREADS=1 cargo run --release --example dbn_layouts

use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};
use std::time::Instant;
fn t(name: &str, flops: f64, mut f: impl FnMut()) {
    f();
    let mut dt = f64::INFINITY;
    for _ in 0..15 {
        let s = Instant::now();
        f();
        dt = dt.min(s.elapsed().as_secs_f64());
    }
    println!(
        "{name:50} {:8.2} ms {:6.1} GFLOP/s",
        dt * 1e3,
        flops / dt / 1e9
    );
}
fn main() {
    let (b, v, h) = (100usize, 5050usize, 1000usize);
    let s = 2 * b;
    let w: Vec<f32> = (0..v * h).map(|k| (k % 7) as f32 * 0.01).collect();
    let vs: Vec<f32> = (0..v * s).map(|k| (k % 5) as f32 * 0.1).collect();
    let mut hs = vec![0f32; h * s];
    let hsamp: Vec<f32> = (0..h * b).map(|k| (k % 2) as f32).collect();
    let mut vout = vec![0f32; v * s];
    let mut inc = vec![0f32; v * h];
    let fl = 2.0 * (b * v * h) as f64;
    let wm = MatRef::from_row_major_slice(&w, v, h);
    for hb in [64, 128, 256, 1000] {
        t(&format!("H0 = V0 W, col blocks {hb}"), fl, || {
            let vm = MatRef::from_column_major_slice_with_stride(&vs, s, v, s).subrows(0, b);
            for (blk, hc) in hs.chunks_mut(hb * s).enumerate() {
                let nj = hc.len() / s;
                let dst =
                    MatMut::from_column_major_slice_with_stride_mut(hc, s, nj, s).subrows_mut(0, b);
                matmul(
                    dst,
                    Accum::Replace,
                    vm,
                    wm.subcols(blk * hb, nj),
                    1.0,
                    Par::Seq,
                );
            }
        });
    }
    // row-major V0 variant
    let vrow: Vec<f32> = (0..b * v).map(|k| (k % 5) as f32 * 0.1).collect();
    for hb in [128, 1000] {
        t(
            &format!("H0 = V0 W, V0 row-major, col blocks {hb}"),
            fl,
            || {
                let vm = MatRef::from_row_major_slice(&vrow, b, v);
                for (blk, hc) in hs.chunks_mut(hb * s).enumerate() {
                    let nj = hc.len() / s;
                    let dst = MatMut::from_column_major_slice_with_stride_mut(hc, s, nj, s)
                        .subrows_mut(0, b);
                    matmul(
                        dst,
                        Accum::Replace,
                        vm,
                        wm.subcols(blk * hb, nj),
                        1.0,
                        Par::Seq,
                    );
                }
            },
        );
    }
    let wcol: Vec<f32> = w.clone(); // interpret as col-major v x h
    let wcm = MatRef::from_column_major_slice(&wcol, v, h);
    for hb in [128, 1000] {
        t(
            &format!("H0 col dst, W col-major, col blocks {hb}"),
            fl,
            || {
                let vm = MatRef::from_column_major_slice_with_stride(&vs, s, v, s).subrows(0, b);
                for (blk, hc) in hs.chunks_mut(hb * s).enumerate() {
                    let nj = hc.len() / s;
                    let dst = MatMut::from_column_major_slice_with_stride_mut(hc, s, nj, s)
                        .subrows_mut(0, b);
                    matmul(
                        dst,
                        Accum::Replace,
                        vm,
                        wcm.subcols(blk * hb, nj),
                        1.0,
                        Par::Seq,
                    );
                }
            },
        );
    }
    for vb in [256, 5050] {
        t(
            &format!("V1 = Hs W' with W col-major, blocks {vb}"),
            fl,
            || {
                let hm = MatRef::from_column_major_slice_with_stride(&hsamp, b, h, b);
                for (blk, vc) in vout.chunks_mut(vb * s).enumerate() {
                    let ni = vc.len() / s;
                    let dst = MatMut::from_column_major_slice_with_stride_mut(vc, s, ni, s)
                        .subrows_mut(b, b);
                    matmul(
                        dst,
                        Accum::Replace,
                        hm,
                        wcm.subrows(blk * vb, ni).transpose(),
                        1.0,
                        Par::Seq,
                    );
                }
            },
        );
    }
    for vb in [128, 256, 512, 5050] {
        t(&format!("V1 = Hs W', blocks {vb}"), fl, || {
            let hm = MatRef::from_column_major_slice_with_stride(&hsamp, b, h, b);
            for (blk, vc) in vout.chunks_mut(vb * s).enumerate() {
                let ni = vc.len() / s;
                let dst =
                    MatMut::from_column_major_slice_with_stride_mut(vc, s, ni, s).subrows_mut(b, b);
                matmul(
                    dst,
                    Accum::Replace,
                    hm,
                    wm.subrows(blk * vb, ni).transpose(),
                    1.0,
                    Par::Seq,
                );
            }
        });
    }
    for wb in [64, 128, 256, 512, 5050] {
        t(&format!("dW = V' H, row blocks {wb}"), 2.0 * fl, || {
            let hm = MatRef::from_column_major_slice_with_stride(&hs, s, h, s);
            for (ic, vc) in inc.chunks_mut(wb * h).zip(vs.chunks(wb * s)) {
                let ni = ic.len() / h;
                matmul(
                    MatMut::from_row_major_slice_mut(ic, ni, h),
                    Accum::Add,
                    MatRef::from_row_major_slice(vc, ni, s),
                    hm,
                    0.001,
                    Par::Seq,
                );
            }
        });
    }
    let mut hrow = vec![0f32; b * h];
    let mut vrowout = vec![0f32; b * v];
    for hb in [128, 256, 1000] {
        t(
            &format!("A: H0 row dst, V0 row, W row, col blocks {hb}"),
            fl,
            || {
                let vm = MatRef::from_row_major_slice(&vrow, b, v);
                let mut j = 0;
                while j < h {
                    let nj = hb.min(h - j);
                    let dst = MatMut::from_row_major_slice_mut(&mut hrow, b, h).subcols_mut(j, nj);
                    matmul(dst, Accum::Replace, vm, wm.subcols(j, nj), 1.0, Par::Seq);
                    j += nj;
                }
            },
        );
    }
    let hsrow: Vec<f32> = (0..b * h).map(|k| (k % 2) as f32).collect();
    for vb in [256, 512, 5050] {
        t(
            &format!("B: V1 row dst, Hs row, W row, blocks {vb}"),
            fl,
            || {
                let hm = MatRef::from_row_major_slice(&hsrow, b, h);
                let mut i = 0;
                while i < v {
                    let ni = vb.min(v - i);
                    let dst =
                        MatMut::from_row_major_slice_mut(&mut vrowout, b, v).subcols_mut(i, ni);
                    matmul(
                        dst,
                        Accum::Replace,
                        hm,
                        wm.subrows(i, ni).transpose(),
                        1.0,
                        Par::Seq,
                    );
                    i += ni;
                }
            },
        );
    }
    let vsrow: Vec<f32> = (0..s * v).map(|k| (k % 5) as f32 * 0.1).collect();
    let hsrow2: Vec<f32> = (0..s * h).map(|k| (k % 3) as f32 * 0.1).collect();
    for wb in [128, 256, 512] {
        t(
            &format!("C: dW, V row, H row, row blocks {wb}"),
            2.0 * fl,
            || {
                let hm = MatRef::from_row_major_slice(&hsrow2, s, h);
                let vm = MatRef::from_row_major_slice(&vsrow, s, v);
                for (blk, ic) in inc.chunks_mut(wb * h).enumerate() {
                    let ni = ic.len() / h;
                    matmul(
                        MatMut::from_row_major_slice_mut(ic, ni, h),
                        Accum::Add,
                        vm.subcols(blk * wb, ni).transpose(),
                        hm,
                        0.001,
                        Par::Seq,
                    );
                }
            },
        );
    }
    t(
        "elementwise inc = m inc - d w ; w += inc (full)",
        0.0,
        || {
            for (i, x) in inc.iter_mut().zip(w.iter()) {
                *i = 0.9 * *i - 1e-5 * *x;
            }
        },
    );
}
