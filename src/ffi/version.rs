//! Version queries. The header's `LDF_VERSION_*` macros are generated from the same
//! Cargo.toml, and the C smoke test checks that they agree with these.

use std::ffi::c_char;

use super::status::guard_or_here;

/// The library version as `major * 10000 + minor * 100 + patch` (compare with
/// `LDF_VERSION_NUMBER` from the header you compiled against). Thread-safe.
#[no_mangle]
pub extern "C" fn ldf_version() -> u32 {
    guard_or_here(0, || crate::VERSION)
}

/// The library version as a static NUL-terminated string such as "0.1.0".
/// Never NULL, never to be freed. Thread-safe.
#[no_mangle]
pub extern "C" fn ldf_version_string() -> *const c_char {
    guard_or_here(std::ptr::null(), || {
        concat!(env!("CARGO_PKG_VERSION"), "\0").as_ptr().cast()
    })
}

/// The C ABI major version: the `N` of the shared library's SONAME `libldf.so.N`
/// (compare with `LDF_ABI_VERSION`). It changes only when the ABI breaks. Thread-safe.
#[no_mangle]
pub extern "C" fn ldf_abi_version() -> u32 {
    guard_or_here(0, || ABI_MAJOR)
}

const ABI_MAJOR: u32 = crate::parse_u32(env!("LDF_ABI_MAJOR"));
