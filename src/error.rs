//! The one error type of the Rust API. Each kind maps to one stable C status code
//! (see `ffi::status`), so a Rust caller and a C caller learn the same thing.

use std::fmt;

/// What went wrong, in a category a caller can branch on, plus a message a user can act on.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Error {
    /// A required pointer argument was NULL (only produced at the C boundary).
    Null(String),
    /// An argument is outside its documented domain (a zero count, an absurd parameter).
    InvalidArgument(String),
    /// The mesh arrays are unusable: non-finite coordinates, an index out of range,
    /// or nothing left after cleaning.
    InvalidMesh(String),
    /// A count whose byte size does not fit in memory addressing.
    TooLarge(String),
    /// A caller-supplied output buffer is smaller than the result.
    BufferTooSmall(String),
    /// A file could not be opened or read.
    Io(String),
    /// A file was read but its content is malformed (truncated, wrong counts, bad syntax).
    Format(String),
    /// A numerical method failed (factorization, convergence).
    Numerical(String),
    /// A progress callback asked the computation to stop.
    Cancelled(String),
    /// A file written by a newer libldf: its format version is above the one this build
    /// reads.
    Unsupported(String),
}

impl Error {
    /// The message alone, without the category.
    pub fn message(&self) -> &str {
        match self {
            Error::Null(m)
            | Error::InvalidArgument(m)
            | Error::InvalidMesh(m)
            | Error::TooLarge(m)
            | Error::BufferTooSmall(m)
            | Error::Io(m)
            | Error::Format(m)
            | Error::Numerical(m)
            | Error::Cancelled(m)
            | Error::Unsupported(m) => m,
        }
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.message())
    }
}

impl std::error::Error for Error {}

/// Shorthand used throughout the crate.
pub type Result<T> = std::result::Result<T, Error>;

/// A vector of `len` default values, or [`Error::TooLarge`] naming `what` when the
/// memory cannot be had: large per-vertex outputs must fail as a status, not abort the
/// host process.
pub(crate) fn try_zeroed<T: Clone + Default>(len: usize, what: &str) -> Result<Vec<T>> {
    let mut v = Vec::new();
    v.try_reserve_exact(len)
        .map_err(|_| Error::TooLarge(format!("{what}: {len} values do not fit in memory")))?;
    v.resize(len, T::default());
    Ok(v)
}

/// A copy of `values`, or [`Error::TooLarge`] when the memory cannot be had: what the
/// loaders copy out of a parsed file is as large as the file, and must fail as a status.
pub(crate) fn try_copy<T: Clone>(values: &[T]) -> Result<Vec<T>> {
    let mut v = Vec::new();
    v.try_reserve_exact(values.len()).map_err(|_| {
        Error::TooLarge(format!(
            "{} stored values ({} bytes) do not fit in memory",
            values.len(),
            std::mem::size_of_val(values)
        ))
    })?;
    v.extend_from_slice(values);
    Ok(v)
}

/// Whether `bytes` of address space can be had now: reserved and freed at once, no
/// page touched (as the eigen-solve's own check), so it fails where the allocations
/// would (an address-space limit, memory and swap too small to overcommit).
pub(crate) fn can_allocate(bytes: u128) -> bool {
    usize::try_from(bytes)
        .ok()
        .filter(|&b| b <= isize::MAX as usize)
        .is_some_and(|b| Vec::<u8>::new().try_reserve_exact(b).is_ok())
}
