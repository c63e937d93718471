//! Turning the caller's raw pointers into checked Rust references and slices. Every
//! pointer is checked for NULL, alignment and a byte size that fits in `isize`.

use crate::error::{Error, Result};

fn byte_size<T>(len: usize, name: &str) -> Result<usize> {
    len.checked_mul(std::mem::size_of::<T>())
        .filter(|&b| b <= isize::MAX as usize)
        .ok_or_else(|| {
            Error::TooLarge(format!(
                "{name}: {len} elements of {} bytes overflow the address space",
                std::mem::size_of::<T>()
            ))
        })
}

fn check_pointer<T>(ptr: *const T, name: &str) -> Result<()> {
    if ptr.is_null() {
        return Err(Error::Null(format!("{name} is NULL")));
    }
    if !(ptr as usize).is_multiple_of(std::mem::align_of::<T>()) {
        return Err(Error::InvalidArgument(format!(
            "{name} is not aligned to {} bytes",
            std::mem::align_of::<T>()
        )));
    }
    Ok(())
}

/// A read-only view of `len` elements at `ptr`.
///
/// # Safety
/// If `ptr` is non-NULL and aligned, it must point to `len` initialized `T`s that stay
/// valid and unmodified for `'a`.
pub(crate) unsafe fn slice<'a, T>(ptr: *const T, len: usize, name: &str) -> Result<&'a [T]> {
    check_pointer(ptr, name)?;
    byte_size::<T>(len, name)?;
    // SAFETY: non-NULL, aligned, size fits isize; validity is the caller's promise.
    Ok(unsafe { std::slice::from_raw_parts(ptr, len) })
}

/// A writable view of `len` elements at `ptr`.
///
/// # Safety
/// If `ptr` is non-NULL and aligned, it must point to `len` writable `T`s not aliased
/// elsewhere for `'a`.
pub(crate) unsafe fn slice_mut<'a, T>(ptr: *mut T, len: usize, name: &str) -> Result<&'a mut [T]> {
    check_pointer(ptr.cast_const(), name)?;
    byte_size::<T>(len, name)?;
    // SAFETY: as for `slice`, plus exclusivity, which the caller promises.
    Ok(unsafe { std::slice::from_raw_parts_mut(ptr, len) })
}

/// Checks that an out-parameter is usable before any work is done.
pub(crate) fn out_ptr<T>(ptr: *mut T, name: &str) -> Result<()> {
    check_pointer(ptr.cast_const(), name)
}

/// Checks that a caller's buffer of `capacity` elements can hold `needed`.
pub(crate) fn capacity(needed: usize, capacity: usize, name: &str) -> Result<()> {
    if capacity < needed {
        return Err(Error::BufferTooSmall(format!(
            "{name} holds {capacity} elements but {needed} are needed"
        )));
    }
    Ok(())
}

/// Reads an optional params pointer (NULL = `default`).
pub(crate) unsafe fn read_params<T: Copy>(params: *const T, default: T) -> Result<T> {
    if params.is_null() {
        return Ok(default);
    }
    // SAFETY: non-NULL; the caller promises one initialised struct.
    Ok(unsafe { slice(params, 1, "params")?[0] })
}

/// A caller's NUL-terminated UTF-8 path.
pub(crate) unsafe fn path_arg<'a>(path: *const std::ffi::c_char) -> Result<&'a str> {
    if path.is_null() {
        return Err(Error::Null("path is NULL".into()));
    }
    // SAFETY: non-NULL; the caller promises a NUL-terminated string.
    unsafe { std::ffi::CStr::from_ptr(path) }
        .to_str()
        .map_err(|_| Error::InvalidArgument("path is not valid UTF-8".into()))
}

/// A C `int` used as a boolean: 0 or 1, anything else refused by name.
pub(crate) fn flag(value: i32, name: &str) -> Result<bool> {
    match value {
        0 => Ok(false),
        1 => Ok(true),
        other => Err(Error::InvalidArgument(format!(
            "{name} is {other}: use 0 or 1"
        ))),
    }
}
