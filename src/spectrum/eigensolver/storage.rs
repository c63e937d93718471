//! The memory of a solve: the size of the Lanczos basis, its zeroed storage (pages
//! mapped where first written, or ahead where a thread would be idle) and the probe that
//! refuses a solve the memory cannot hold.

use super::*;

/// The most bytes the Lanczos basis may take for the first fill to grow to
/// [`FIRST_FILL`] times the wanted count (beyond it the basis is the classical twice
/// the count, and restarts come sooner): 512 MiB, so `k = 100` takes the larger basis
/// up to about 150k vertices and the memory stated above for 200k holds.
pub(super) const BASIS_BYTES: usize = 512 << 20;

/// How far the basis may grow, in multiples of the wanted count, when memory allows.
/// Block Lanczos on shift-invert converges the 120 pairs of `k = 100` within 2.7 to
/// 3.2 times as many columns without a restart (TOSCA david0 320, cat0 368, SCAPE
/// mesh000 and FAUST tr_reg_000 384): a basis that holds them saves every thick-restart
/// rotation (an `n x m x keep` product each, the largest single cost of the restarted
/// run), for a few more Rayleigh–Ritz looks on the way.
pub(super) const FIRST_FILL: f64 = 3.5;

/// `(max_dim, keep)`: the basis size (a multiple of the block, smaller than `n`) and
/// the columns kept at a thick restart.
pub(super) fn basis_size(count: usize, n: usize) -> Result<(usize, usize)> {
    pub(super) const W: usize = LANES;
    // Room for the wanted pairs, the kept extra Ritz vectors and a few blocks of new
    // directions; as much as [`FIRST_FILL`] asks when that fits [`BASIS_BYTES`].
    let classical = (2 * count).max(count + 4 * W).div_ceil(W) * W;
    #[cfg(test)]
    let (fill, budget) = (
        testing::seam::FIRST_FILL.get().unwrap_or(FIRST_FILL),
        testing::seam::BASIS_BYTES.get().unwrap_or(BASIS_BYTES),
    );
    #[cfg(not(test))]
    let (fill, budget) = (FIRST_FILL, BASIS_BYTES);
    let roomy = ((fill * count as f64) as usize).div_ceil(W) * W;
    let mut max_dim = if (roomy + W) * n * 8 <= budget {
        roomy.max(classical)
    } else {
        classical
    };
    if max_dim + 2 * W > n {
        max_dim = (n.saturating_sub(2 * W) / W) * W;
    }
    if max_dim < count + W {
        return Err(Error::Numerical(format!(
            "the eigensolver needs a basis of {} vectors on a mesh of {n} vertices",
            count + 2 * W
        )));
    }
    // Kept at a restart: the wanted pairs plus half of the rest (Wu & Simon's advice),
    // leaving at least one block to expand.
    let keep = (count + (max_dim - count) / 2).min(max_dim - W);
    Ok((max_dim, keep))
}

/// A zero `nrows x ncols` column-major matrix from the system's zeroed allocation: its
/// pages are mapped where it is first written, so columns never reached cost nothing
/// and the mapping is shared by the threads that write it (a faer `Mat::zeros` writes
/// every entry, on one thread, before anything else can start). Mapping fresh pages is
/// not free: `Mat::zeros(12 500, 352)` alone took 35 ms here (so about 43 ms for the
/// whole `12 500 x 432` Lanczos basis of SCAPE, `k = 100`: a seventh of the solve), and
/// a fresh `12 500 x 100` buffer about 9 ms.
pub(super) struct Columns {
    pub(super) data: Vec<f64>,
    pub(super) nrows: usize,
    pub(super) ncols: usize,
}

impl Columns {
    pub(super) fn zeroed(nrows: usize, ncols: usize) -> Columns {
        Columns {
            data: crate::linalg::pages::zeroed_huge(nrows * ncols),
            nrows,
            ncols,
        }
    }

    /// A copy of `m` (for the test seam).
    #[cfg(test)]
    pub(super) fn of(m: MatRef<'_, f64>) -> Columns {
        let mut c = Columns::zeroed(m.nrows(), m.ncols());
        c.as_mut().copy_from(m);
        c
    }

    pub(super) fn ncols(&self) -> usize {
        self.ncols
    }

    pub(super) fn as_ref(&self) -> MatRef<'_, f64> {
        MatRef::from_column_major_slice(&self.data, self.nrows, self.ncols)
    }

    pub(super) fn as_mut(&mut self) -> MatMut<'_, f64> {
        MatMut::from_column_major_slice_mut(&mut self.data, self.nrows, self.ncols)
    }

    /// Maps the pages of the first `columns` columns ([`map_pages`]).
    pub(super) fn map_columns(&mut self, columns: usize) {
        let len = (self.nrows * columns).min(self.data.len());
        map_pages(&mut self.data[..len]);
    }
}

/// Maps the pages of zero memory by writing one zero into each, so that a thread which
/// would be idle does it ahead of the first real write.
pub(super) fn map_pages(zeros: &mut [f64]) {
    pub(super) const PAGE_VALUES: usize = 4096 / std::mem::size_of::<f64>();
    // Hidden from the optimizer, which may know the allocation is zero already.
    let zeros = std::hint::black_box(zeros);
    for x in zeros.iter_mut().step_by(PAGE_VALUES) {
        *x = 0.0;
    }
}

/// The storage of a Lanczos basis, `n x (max_dim + block)` ([`basis_size`]), and the
/// columns kept at a restart; its first columns can be mapped ahead
/// ([`Columns::map_columns`]) while the factorization runs.
pub(super) struct BasisStorage {
    pub(super) columns: Columns,
    pub(super) max_dim: usize,
    pub(super) keep: usize,
}

impl BasisStorage {
    pub(super) fn new(count: usize, n: usize) -> Result<BasisStorage> {
        let (max_dim, keep) = basis_size(count, n)?;
        Ok(BasisStorage {
            columns: Columns::zeroed(n, max_dim + LANES),
            max_dim,
            keep,
        })
    }
}

/// Zero output buffers of the accepted pairs, mapped ahead where a thread would be idle
/// (during a Rayleigh–Ritz look's dense eigen-decomposition: [`look`]): the Ritz
/// vectors (`n x tight`) and their row-major pencil form (`n x k`, [`to_pencil`]).
/// Their pages otherwise cost the accepting look about 20 ms on SCAPE (`k = 100`),
/// mapped by the thread that writes them.
pub(super) struct Premapped {
    /// The buffers (allocated at the first [`Premapped::map`]) and how many of their
    /// leading values are mapped.
    pub(super) vectors: Mutex<(Option<Columns>, usize)>,
    pub(super) pencil: Mutex<(Option<Vec<f64>>, usize)>,
    pub(super) shape: (usize, usize, usize),
}

impl Premapped {
    /// For `n` rows, `tight` Ritz vectors and `k` pencil columns.
    pub(super) fn new(n: usize, tight: usize, k: usize) -> Premapped {
        Premapped {
            vectors: Mutex::new((None, 0)),
            pencil: Mutex::new((None, 0)),
            shape: (n, tight, k),
        }
    }

    /// Maps up to `budget` more values of the buffers (the Ritz vectors first), where a
    /// look of `m` columns leaves time for about `m^3 / 16` values: a page costs about as
    /// long to map as the decomposition takes for a few hundred thousand flops (SCAPE:
    /// 10 MB of vectors in 7-9 ms, against 6.5 ms for the look at 240 columns and 16 ms
    /// at 344). Mapping a whole buffer per look made SCAPE's first look wait 8 ms more,
    /// and on a large mesh would make it wait for the whole `n x k` buffer.
    pub(super) fn map(&self, mut budget: usize) {
        let (n, tight, k) = self.shape;
        let mut vectors = self.vectors.lock().unwrap_or_else(|e| e.into_inner());
        let (buffer, done) = &mut *vectors;
        let buffer = buffer.get_or_insert_with(|| Columns::zeroed(n, tight));
        let end = done.saturating_add(budget).min(buffer.data.len());
        map_pages(&mut buffer.data[*done..end]);
        budget -= end - *done;
        *done = end;
        let mut pencil = self.pencil.lock().unwrap_or_else(|e| e.into_inner());
        let (buffer, done) = &mut *pencil;
        let buffer = buffer.get_or_insert_with(|| crate::linalg::pages::zeroed_huge(n * k));
        let end = done.saturating_add(budget).min(buffer.len());
        map_pages(&mut buffer[*done..end]);
        *done = end;
    }

    /// Zero `nrows x ncols` storage: the mapped one when it has that shape.
    pub(super) fn vectors(&self, nrows: usize, ncols: usize) -> Columns {
        let mut slot = self.vectors.lock().unwrap_or_else(|e| e.into_inner());
        slot.1 = 0;
        match slot.0.take() {
            Some(c) if (c.nrows, c.ncols) == (nrows, ncols) => c,
            _ => Columns::zeroed(nrows, ncols),
        }
    }

    /// `len` zeros: the mapped pencil buffer when it has that length.
    pub(super) fn pencil(&self, len: usize) -> Vec<f64> {
        let mut slot = self.pencil.lock().unwrap_or_else(|e| e.into_inner());
        slot.1 = 0;
        match slot.0.take() {
            Some(p) if p.len() == len => p,
            _ => crate::linalg::pages::zeroed_huge(len),
        }
    }
}

/// The basis size of the first Rayleigh–Ritz look: twice the wanted count (where the
/// classical restarted run looks first), a multiple of the block.
pub(super) fn first_check(count: usize, max_dim: usize) -> usize {
    ((2 * count).div_ceil(LANES) * LANES).clamp(LANES, max_dim)
}

/// Columns to add before the next look when `missing` wanted pairs have not converged:
/// 2.5 columns per missing pair, at least one block. From the look at twice the count,
/// the meshes of [`FIRST_FILL`] needed 2.0-2.7; a look costs about as much as three
/// blocks at these sizes (the dense eigen-decomposition: 12 ms at `m = 240`, 35 ms at
/// 384, SCAPE), so overshooting by a block or two is cheaper than looking again
/// (2 columns per pair: SCAPE 384 solves with three looks; 2.5: 392 with two; both before
/// the margin converged only to [`MARGIN_TOLERANCE`]).
pub(super) fn further_columns(missing: usize) -> usize {
    (5 * missing).div_ceil(2 * LANES).max(1) * LANES
}

/// The basis storage of a main run, its first look's columns mapped.
pub(super) fn new_storage(wanted: usize, n: usize) -> Result<BasisStorage> {
    let mut storage = BasisStorage::new(wanted, n)?;
    let first = first_check(wanted, storage.max_dim);
    storage.columns.map_columns(first);
    Ok(storage)
}

/// Refuses, before any work, a solve whose largest buffers cannot be had: `k` close to
/// `n` on a large mesh (every pair of a 28k-vertex mesh takes the dense path's `n x n`
/// matrices, 19 GB) must give [`Error::TooLarge`] with the figure, not an allocation
/// failure inside faer. The estimate counts the dense path's matrix, eigenvectors and
/// workspace (`3 n^2` doubles) or the Lanczos basis (`max(2 wanted, wanted + 32) + 16`
/// columns of `n`), and the result (`2 n k`, column- and row-major); the factor, a
/// fraction of that on a mesh, is left out. The probe reserves that much address space
/// and frees it at once, touching no page: it fails where the allocations would (an
/// address-space limit, memory and swap too small to overcommit).
pub(super) fn check_memory(n: usize, k: usize, wanted: usize, dense: bool) -> Result<()> {
    let columns = if dense {
        3 * n
    } else {
        (2 * wanted).max(wanted + 4 * BLOCK) + 2 * BLOCK
    };
    let doubles = (n as u128) * (columns as u128 + 2 * k as u128);
    let bytes = 8 * doubles;
    let fits = usize::try_from(bytes)
        .ok()
        .is_some_and(|b| Vec::<u8>::new().try_reserve_exact(b).is_ok());
    if fits {
        return Ok(());
    }
    let path = if dense {
        "a dense eigendecomposition"
    } else {
        "a Lanczos basis"
    };
    Err(Error::TooLarge(format!(
        "k = {k} eigenpairs of a {n}-vertex mesh need about {:.1} GB ({path} and the \
         result), which cannot be allocated; ask for fewer pairs",
        bytes as f64 / 1e9
    )))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The plain norms must agree with faer's careful one, for blocks of every length
    /// around a few row counts (an empty block included).
    /// Mapping pages ahead writes nothing but zeros, stops at the storage's end, and the
    /// buffers mapped ahead are handed out only in the shape asked for (else fresh zeros
    /// of that shape), each once.
    #[test]
    fn premapped_storage_is_zero_and_of_the_shape_asked_for() {
        let (n, tight, k) = (1000, 5, 4);
        let mut c = Columns::zeroed(n, tight);
        c.map_columns(tight + 3);
        assert!(c.data.iter().all(|&x| x == 0.0));
        assert_eq!((c.as_ref().nrows(), c.as_ref().ncols()), (n, tight));

        let p = Premapped::new(n, tight, k);
        p.map(3000);
        assert_eq!(p.vectors.lock().unwrap().1, 3000);
        assert_eq!(p.pencil.lock().unwrap().1, 0);
        p.map(4000);
        assert_eq!(p.vectors.lock().unwrap().1, n * tight);
        assert_eq!(p.pencil.lock().unwrap().1, 2000);
        p.map(usize::MAX / 2);
        assert_eq!(p.pencil.lock().unwrap().1, n * k);
        let other = p.vectors(n, tight + 1);
        assert_eq!((other.nrows, other.ncols), (n, tight + 1));
        // The mismatch dropped the mapped buffer: the next request gets fresh zeros.
        let again = p.vectors(n, tight);
        assert_eq!((again.nrows, again.ncols), (n, tight));
        assert!(again.data.iter().all(|&x| x == 0.0));
        let pencil = p.pencil(n * k);
        assert_eq!(pencil.len(), n * k);
        assert!(pencil.iter().all(|&x| x == 0.0));
        assert!(p.pencil.lock().unwrap().0.is_none());
        assert_eq!(p.pencil(7).len(), 7);
    }
}
