//! Large working buffers on the kernel's transparent huge pages where it offers them.
//!
//! A strip's rows, their horizontal pass and each block's vegetation height are tens of
//! megabytes that a run touches for the first time; in 4 KiB pages that is one page fault
//! (and one zeroed page) per 4 KiB, a tenth of a realistic 4000² run's CPU. Asking for
//! 2 MiB pages (`madvise(MADV_HUGEPAGE)`) before the first touch lets Linux, when it is
//! set to `madvise` or `always`, fault them in 2 MiB at a time. Elsewhere, or when the
//! kernel declines, the buffers are ordinary memory: only the number of faults changes,
//! never a value.

/// Huge pages are 2 MiB on the platforms that have them here.
const HUGE: usize = 2 << 20;

/// Buffers smaller than this are left alone (they hold at most one whole huge page).
const MIN_BYTES: usize = 2 * HUGE;

/// An empty vector with room for `cap` elements, its memory advised for huge pages.
pub fn with_capacity<T>(cap: usize) -> Vec<T> {
    let mut v = Vec::with_capacity(cap);
    advise(&mut v);
    v
}

/// A vector of `len` copies of `value` whose memory was advised for huge pages before
/// it was first written.
pub fn filled<T: Copy>(len: usize, value: T) -> Vec<T> {
    let mut v = with_capacity(len);
    v.resize(len, value);
    v
}

/// `len` copies of `value` in `v`'s memory (its values dropped), a new allocation
/// advised for huge pages when `v` has too little room ([`reserve`]).
pub fn refilled<T: Copy>(mut v: Vec<T>, len: usize, value: T) -> Vec<T> {
    v.clear();
    resize(&mut v, len, value);
    v
}

/// Makes room in `v` for `cap` elements: when it has less, moves its values to a new
/// allocation advised for huge pages before its first write.
pub fn reserve<T: Copy>(v: &mut Vec<T>, cap: usize) {
    if cap > v.capacity() {
        let mut grown = with_capacity(cap);
        grown.extend_from_slice(v);
        *v = grown;
    }
}

/// Grows (or shrinks) `v` to `len` elements of `value`, any new allocation advised for
/// huge pages ([`reserve`]).
pub fn resize<T: Copy>(v: &mut Vec<T>, len: usize, value: T) {
    reserve(v, len);
    v.resize(len, value);
}

/// Advises the whole 2 MiB pages inside `v`'s unused capacity for huge pages.
#[allow(unsafe_code)]
fn advise<T>(v: &mut Vec<T>) {
    let bytes = (v.capacity() - v.len()) * std::mem::size_of::<T>();
    if !cfg!(target_os = "linux") || bytes < MIN_BYTES {
        return;
    }
    let start = v.as_mut_ptr().wrapping_add(v.len()) as usize;
    let (lo, hi) = (start.next_multiple_of(HUGE), (start + bytes) / HUGE * HUGE);
    if hi <= lo {
        return;
    }
    #[cfg(target_os = "linux")]
    // SAFETY: `lo..hi` lies inside `v`'s allocation, which is live for the call and
    // whose pages past `v.len()` hold no values yet. MADV_HUGEPAGE changes only how the
    // kernel backs the pages, never their contents; its failure (a kernel without
    // transparent huge pages) leaves ordinary pages, so the result is ignored.
    unsafe {
        let _ = rustix::mm::madvise(
            lo as *mut std::ffi::c_void,
            hi - lo,
            rustix::mm::Advice::LinuxHugepage,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn buffers_hold_what_was_asked_whatever_their_pages() {
        let v = filled(3 << 20, 1.5f32);
        assert_eq!(v.len(), 3 << 20);
        assert!(v.iter().all(|&x| x == 1.5));
        let mut w = vec![7u32; 10];
        resize(&mut w, 5 << 20, 2);
        assert_eq!(&w[..10], &[7; 10]);
        assert!(w[10..].iter().all(|&x| x == 2));
        assert_eq!(w.len(), 5 << 20);
        resize(&mut w, 4, 9);
        assert_eq!(w, vec![7; 4]);
    }

    /// The `VmFlags` of the mapping holding `addr`, from `/proc/self/smaps`.
    fn vm_flags(addr: usize) -> Option<String> {
        let smaps = std::fs::read_to_string("/proc/self/smaps").ok()?;
        let mut inside = false;
        for line in smaps.lines() {
            let range = line.split_whitespace().next().unwrap_or("");
            if let Some((lo, hi)) = range.split_once('-') {
                if let (Ok(lo), Ok(hi)) =
                    (usize::from_str_radix(lo, 16), usize::from_str_radix(hi, 16))
                {
                    inside = (lo..hi).contains(&addr);
                    continue;
                }
            }
            if inside {
                if let Some(flags) = line.strip_prefix("VmFlags:") {
                    return Some(flags.trim().to_string());
                }
            }
        }
        None
    }

    #[test]
    fn a_large_buffer_is_advised_for_huge_pages_where_the_kernel_takes_advice() {
        let mode = std::fs::read_to_string("/sys/kernel/mm/transparent_hugepage/enabled");
        if !mode.is_ok_and(|m| m.contains("[madvise]")) {
            return; // no advice to see: huge pages are always or never used here
        }
        let v: Vec<f32> = with_capacity(16 << 20);
        let inner = (v.as_ptr() as usize).next_multiple_of(HUGE);
        let flags = vm_flags(inner).expect("the buffer's mapping is in smaps");
        assert!(flags.split(' ').any(|f| f == "hg"), "VmFlags: {flags}");
        // A small one is left alone.
        let small: Vec<f32> = with_capacity(1000);
        let flags = vm_flags(small.as_ptr() as usize).unwrap_or_default();
        assert!(!flags.split(' ').any(|f| f == "hg"), "VmFlags: {flags}");
    }
}
