//! The one module that calls the operating system and the CPU directly (`unsafe`): maps file
//! ranges for reading, prefetches cache lines, exchanges two folders atomically and locks a file.
//! Everything else in the workspace denies `unsafe_code`.
#![allow(unsafe_code)]

use std::fs::File;
use std::path::Path;

/// Maps `len` bytes of `file` from byte `at` for reading (pages populated up front).
///
/// Why this is sound: the map is read-only and private, and the caller has checked that the
/// range lies inside the file. Should another process truncate the file while it is mapped, a
/// read of the vanished pages faults (SIGBUS): the documented caveat of reading by position
/// (see `records`).
pub(crate) fn map_read_only(file: &File, at: u64, len: usize) -> std::io::Result<memmap2::Mmap> {
    // SAFETY: read-only private map of a checked range (see above).
    unsafe {
        memmap2::MmapOptions::new()
            .offset(at)
            .len(len)
            .populate()
            .map(file)
    }
}

/// Hints the CPU to fetch the cache line `ahead` bytes past `at` in `bytes` (nothing when that
/// is past the end, or off x86-64). Record loops call it once per record: hardware prefetchers
/// stop at 4 KiB page boundaries, and a freshly mapped page then costs a full memory latency.
#[inline(always)]
pub fn prefetch(bytes: &[u8], at: usize) {
    #[cfg(target_arch = "x86_64")]
    if let Some(p) = bytes.get(at) {
        // SAFETY: a prefetch of an address inside `bytes`; it never faults and reads nothing.
        unsafe {
            use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
            _mm_prefetch::<_MM_HINT_T0>(p as *const u8 as *const i8);
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (bytes, at);
}

/// Exchanges two folders atomically.
#[cfg(target_os = "linux")]
pub(crate) fn exchange(a: &Path, b: &Path) -> std::io::Result<()> {
    use std::os::unix::ffi::OsStrExt;
    let ca = std::ffi::CString::new(a.as_os_str().as_bytes())?;
    let cb = std::ffi::CString::new(b.as_os_str().as_bytes())?;
    // SAFETY: both are valid NUL-terminated paths; the call only reads them.
    let r = unsafe {
        libc::renameat2(
            libc::AT_FDCWD,
            ca.as_ptr(),
            libc::AT_FDCWD,
            cb.as_ptr(),
            libc::RENAME_EXCHANGE,
        )
    };
    if r == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

#[cfg(not(target_os = "linux"))]
pub(crate) fn exchange(_a: &Path, _b: &Path) -> std::io::Result<()> {
    Err(std::io::Error::other("no atomic folder exchange here"))
}

#[cfg(unix)]
pub(crate) fn try_lock(file: &File) -> std::io::Result<bool> {
    use std::os::unix::io::AsRawFd;
    // SAFETY: flock on a file descriptor we own.
    let r = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
    if r == 0 {
        return Ok(true);
    }
    let e = std::io::Error::last_os_error();
    if e.raw_os_error() == Some(libc::EWOULDBLOCK) {
        Ok(false)
    } else {
        Err(e)
    }
}

#[cfg(not(unix))]
pub(crate) fn try_lock(_file: &File) -> std::io::Result<bool> {
    Ok(true)
}
