//! The engine's reply segment mapped a second time, at an address the learner owns.
//!
//! Python's arrays view the results through this second mapping, never through iceoryx2's own: the
//! same physical pages (zero copy), but a mapping that outlives the client. When the client closes
//! while arrays still live, the mapping is swapped, in one step, for private read-only copies of the
//! results the client still held ([`SharedPages::keep_private`]); every iceoryx2 port, node, file and
//! descriptor can then go, and the arrays keep their addresses and contents until they are freed.

use std::io;

use crate::error::IpcError;

/// A second mapping of one shared-memory mapping of this process (Linux `mremap` with an old size of 0).
#[derive(Debug)]
pub struct SharedPages {
    /// Where iceoryx2 mapped the segment.
    source: usize,
    /// Where this process mapped it a second time.
    base: usize,
    len: usize,
}

// SAFETY: the struct holds addresses, not references; the mapping it owns is valid until `Drop`,
// whichever thread drops it, and it is only ever read through (read-only views).
unsafe impl Send for SharedPages {}
// SAFETY: as above; `keep_private` replaces the pages atomically with identical contents.
unsafe impl Sync for SharedPages {}

impl SharedPages {
    /// Maps a second time the whole shared mapping that holds `ptr`.
    pub fn alias(ptr: *const u8) -> Result<SharedPages, IpcError> {
        let at = ptr as usize;
        let (start, end) = shared_mapping_at(at)
            .map_err(|e| pages_error("finding the reply segment's mapping", e))?;
        // SAFETY: [start, end) is a shared mapping of this process (read from /proc/self/maps); an old
        // size of 0 asks the kernel for a new mapping of the same pages, leaving the old one as it is.
        let base = unsafe {
            libc::mremap(
                start as *mut libc::c_void,
                0,
                end - start,
                libc::MREMAP_MAYMOVE,
            )
        };
        if base == libc::MAP_FAILED {
            return Err(pages_error(
                "mapping the reply segment a second time",
                io::Error::last_os_error(),
            ));
        }
        Ok(SharedPages {
            source: start,
            base: base as usize,
            len: end - start,
        })
    }

    /// Whether `[ptr, ptr + len)` lies in the segment.
    pub fn holds(&self, ptr: *const u8, len: usize) -> bool {
        let at = ptr as usize;
        at >= self.source && at + len <= self.source + self.len
    }

    /// Where the bytes at `ptr` (in iceoryx2's mapping, inside the segment) are in this one.
    pub fn translate(&self, ptr: *const u8) -> *const u8 {
        debug_assert!(self.holds(ptr, 0));
        (self.base + (ptr as usize - self.source)) as *const u8
    }

    /// Replaces the mapping, at the same address, by private read-only pages holding a copy of the
    /// byte ranges `keep` (iceoryx2 addresses, inside the segment); the rest reads as zeros. After
    /// this nothing of the engine's memory is mapped here.
    pub fn keep_private(&self, keep: &[(*const u8, usize)]) -> Result<(), IpcError> {
        // SAFETY: a fresh private anonymous mapping of `len` bytes; checked below.
        let copy = unsafe {
            libc::mmap(
                std::ptr::null_mut(),
                self.len,
                libc::PROT_READ | libc::PROT_WRITE,
                libc::MAP_PRIVATE | libc::MAP_ANONYMOUS,
                -1,
                0,
            )
        };
        if copy == libc::MAP_FAILED {
            return Err(pages_error(
                "copying the last results",
                io::Error::last_os_error(),
            ));
        }
        for &(ptr, n) in keep {
            if self.holds(ptr, n) {
                let off = ptr as usize - self.source;
                // SAFETY: both ranges lie inside mappings of `len` bytes (checked by `holds`) and are
                // distinct mappings, so they do not overlap.
                unsafe {
                    std::ptr::copy_nonoverlapping(
                        (self.base + off) as *const u8,
                        copy.cast::<u8>().add(off),
                        n,
                    )
                };
            }
        }
        // SAFETY: `copy` is ours; making it read-only matches the views, which never write.
        let protected = unsafe { libc::mprotect(copy, self.len, libc::PROT_READ) };
        // SAFETY: moves `copy` over our own second mapping (same length), which the kernel unmaps in
        // the same step: an array reading meanwhile sees the same bytes before and after.
        let moved = if protected == 0 {
            unsafe {
                libc::mremap(
                    copy,
                    self.len,
                    self.len,
                    libc::MREMAP_MAYMOVE | libc::MREMAP_FIXED,
                    self.base as *mut libc::c_void,
                )
            }
        } else {
            libc::MAP_FAILED
        };
        if moved == libc::MAP_FAILED {
            let e = io::Error::last_os_error();
            // SAFETY: `copy` is still ours when it was not moved.
            unsafe { libc::munmap(copy, self.len) };
            return Err(pages_error("keeping the last results in private memory", e));
        }
        Ok(())
    }
}

impl Drop for SharedPages {
    fn drop(&mut self) {
        // SAFETY: the mapping is ours and no view of it is left (the views keep this value alive).
        unsafe { libc::munmap(self.base as *mut libc::c_void, self.len) };
    }
}

fn pages_error(what: &str, e: io::Error) -> IpcError {
    IpcError::Iceoryx {
        what: what.to_string(),
        message: e.to_string(),
    }
}

/// The bounds of the shared mapping of this process that holds address `at` (from /proc/self/maps).
fn shared_mapping_at(at: usize) -> io::Result<(usize, usize)> {
    let maps = std::fs::read_to_string("/proc/self/maps")?;
    for line in maps.lines() {
        let mut fields = line.split_whitespace();
        let (Some(range), Some(perms)) = (fields.next(), fields.next()) else {
            continue;
        };
        let Some((a, b)) = range.split_once('-') else {
            continue;
        };
        let (Ok(a), Ok(b)) = (usize::from_str_radix(a, 16), usize::from_str_radix(b, 16)) else {
            continue;
        };
        if (a..b).contains(&at) {
            if perms.as_bytes().get(3) != Some(&b's') {
                return Err(io::Error::other(format!(
                    "the mapping at {at:#x} is not shared ({perms})"
                )));
            }
            return Ok((a, b));
        }
    }
    Err(io::Error::other(format!(
        "no mapping holds address {at:#x}"
    )))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shared(len: usize) -> *mut u8 {
        // SAFETY: a fresh shared anonymous mapping, checked.
        let p = unsafe {
            libc::mmap(
                std::ptr::null_mut(),
                len,
                libc::PROT_READ | libc::PROT_WRITE,
                libc::MAP_SHARED | libc::MAP_ANONYMOUS,
                -1,
                0,
            )
        };
        assert_ne!(p, libc::MAP_FAILED);
        p.cast()
    }

    #[test]
    fn an_alias_shows_the_same_pages_and_keeps_a_private_copy_after_the_source_goes() {
        let len = 4 * 4096;
        let src = shared(len);
        // SAFETY: inside the mapping just made.
        unsafe {
            *src.add(100) = 7;
            *src.add(9000) = 9;
        }
        let pages = SharedPages::alias(src.wrapping_add(5000)).unwrap();
        let seen = pages.translate(src.wrapping_add(100));
        // SAFETY: the alias maps the same pages.
        unsafe {
            assert_eq!(*seen, 7);
            *src.add(100) = 8;
            assert_eq!(*seen, 8, "the alias is the same memory, not a copy");
        }
        pages.keep_private(&[(src.wrapping_add(100), 1)]).unwrap();
        // SAFETY: the source is ours; after it goes, the alias's address must still read the copy.
        unsafe {
            *src.add(100) = 1;
            libc::munmap(src.cast(), len);
            assert_eq!(*seen, 8, "kept: the copy taken before the source changed");
            assert_eq!(
                *pages.translate(src.wrapping_add(9000)),
                0,
                "not kept: reads as zeros"
            );
        }
    }

    #[test]
    fn a_private_mapping_is_refused() {
        let mut v = vec![0u8; 64];
        assert!(SharedPages::alias(v.as_mut_ptr()).is_err());
    }
}
