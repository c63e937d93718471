//! Transparent huge pages for the large, short-lived work buffers of the numerics (the
//! eigensolver's Lanczos basis and Ritz vectors). A fresh 4 KiB page costs about 3.5 us
//! to map on the virtual machines libldf is measured on, so the `12 500 x 432` basis of
//! a SCAPE spectrum alone costs about 30 ms in page faults; advised, its 2 MiB extents
//! are mapped in one fault each (the same 34 MB in about 3 ms when the kernel has huge
//! pages free). The advice is only that: where transparent huge pages are off, or the
//! kernel has none free, the buffer is mapped as before.
//!
//! Why this module holds `unsafe` outside `ffi/`: the numerics that need the buffers
//! (`spectrum::eigensolver`, `linalg::cholesky`) sit below the C ABI and must not import
//! it, and `madvise` has no safe wrapper in `std` or `libc`. The unsafe part is the one
//! system call below, with its `SAFETY:` argument; everything else is safe Rust, and
//! the rest of `linalg` stays under `deny(unsafe_code)`.

/// Asks the kernel to back the whole 2 MiB extents of `buffer` with transparent huge
/// pages (`madvise(MADV_HUGEPAGE)`). Call it before the buffer's pages are first
/// written. No effect on buffers shorter than two extents, or off Linux.
pub(crate) fn advise_huge_pages(buffer: &mut [f64]) {
    #[cfg(target_os = "linux")]
    {
        const EXTENT: usize = 2 << 20;
        let start = buffer.as_mut_ptr() as usize;
        let end = start + std::mem::size_of_val(buffer);
        let (first, last) = (start.next_multiple_of(EXTENT), end / EXTENT * EXTENT);
        if last > first {
            // SAFETY: `[first, last)` lies inside `buffer`, which the caller holds
            // exclusively, and `first` is page aligned. MADV_HUGEPAGE changes neither
            // the contents nor the validity of any byte: it only marks the range as
            // eligible for huge pages (a refusal, e.g. EINVAL where transparent huge
            // pages are compiled out, leaves it as it was, so the result is ignored).
            unsafe {
                libc::madvise(
                    first as *mut libc::c_void,
                    last - first,
                    libc::MADV_HUGEPAGE,
                );
            }
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = buffer;
}

/// `len` zeros from the system's zeroed allocation, advised for huge pages
/// ([`advise_huge_pages`]): pages are mapped where first written.
pub(crate) fn zeroed_huge(len: usize) -> Vec<f64> {
    let mut v = vec![0.0; len];
    advise_huge_pages(&mut v);
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Zeros of the length asked for, small or spanning several extents, writable; and,
    /// where the kernel has transparent huge pages, the buffer's whole extents are
    /// marked for them (`hg` in the mapping's `VmFlags`, `/proc/self/smaps`).
    #[test]
    fn zeroed_huge_is_zero_writable_and_advised() {
        for len in [0, 1, 1000, 3 << 20] {
            let mut v = zeroed_huge(len);
            assert_eq!(v.len(), len);
            assert!(v.iter().all(|&x| x == 0.0));
            for x in v.iter_mut().step_by(512) {
                *x = 1.5;
            }
            assert_eq!(v.iter().filter(|&&x| x == 1.5).count(), len.div_ceil(512));
        }
        #[cfg(target_os = "linux")]
        {
            if !std::path::Path::new("/sys/kernel/mm/transparent_hugepage/enabled").exists() {
                return;
            }
            let v = zeroed_huge(3 << 20); // 24 MiB: several whole 2 MiB extents
            let inside = v.as_ptr() as usize + (12 << 20);
            let smaps = std::fs::read_to_string("/proc/self/smaps").unwrap();
            let mut in_range = false;
            let mut flags = None;
            for line in smaps.lines() {
                if let Some((range, _)) = line.split_once(' ') {
                    if let Some((a, b)) = range.split_once('-') {
                        if let (Ok(a), Ok(b)) =
                            (usize::from_str_radix(a, 16), usize::from_str_radix(b, 16))
                        {
                            in_range = (a..b).contains(&inside);
                            continue;
                        }
                    }
                }
                if in_range {
                    if let Some(f) = line.strip_prefix("VmFlags:") {
                        flags = Some(f.to_string());
                    }
                }
            }
            let flags = flags.expect("the buffer's mapping is in /proc/self/smaps");
            assert!(
                flags.split_whitespace().any(|f| f == "hg"),
                "VmFlags:{flags}"
            );
        }
    }
}
