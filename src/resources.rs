//! Process CPU time and memory, for the benchmark figures; and how the
//! allocator keeps the frame buffers.

/// Keeps freed frame-sized buffers in the process for reuse. Every stage
/// allocates its output images afresh (OpenCV's API), and glibc serves
/// blocks this large with mmap or returns them to the system at the heap's
/// top, so each frame faulted about 5 MB of pages in again (1080p: 1200
/// page faults per frame, ~10% of the CPU time in the kernel). With a fixed
/// mmap threshold of 64 MiB and no trimming below 1 GiB, the buffers of
/// one frame serve the next: 150 faults per frame. Peak RSS is unchanged
/// (the same buffers are live at the peak either way); call once, first.
pub fn retain_freed_buffers() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only sets allocator parameters; called before any
    // thread starts.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 64 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 1 << 30);
    }
}

/// User + system CPU seconds of this process (all threads) so far.
pub fn cpu_seconds() -> f64 {
    // SAFETY: getrusage writes one plain struct; zeroed is a valid value.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    if unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut usage) } != 0 {
        return f64::NAN;
    }
    let secs = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    secs(usage.ru_utime) + secs(usage.ru_stime)
}

/// Peak resident set size since start or the last [`reset_peak_rss`], in
/// bytes (Linux `VmHWM`); `None` where /proc does not tell.
pub fn peak_rss_bytes() -> Option<u64> {
    proc_status_kib("VmHWM:").map(|k| k * 1024)
}

/// Current resident set size in bytes (Linux `VmRSS`).
pub fn rss_bytes() -> Option<u64> {
    proc_status_kib("VmRSS:").map(|k| k * 1024)
}

/// Starts a new peak-RSS window (Linux 4.0+); false where unsupported.
pub fn reset_peak_rss() -> bool {
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

fn proc_status_kib(key: &str) -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with(key))?;
    line[key.len()..]
        .trim()
        .trim_end_matches("kB")
        .trim()
        .parse()
        .ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cpu_time_grows_with_work() {
        let before = cpu_seconds();
        let mut x = 0u64;
        for i in 0..20_000_000u64 {
            x = x.wrapping_mul(6364136223846793005).wrapping_add(i);
        }
        std::hint::black_box(x);
        assert!(cpu_seconds() > before);
    }

    /// Measured while the block is resident, not against a base taken
    /// before it: tests run in parallel in one process, and memory another
    /// test frees between the two readings let the block reuse it (a
    /// clean-clone CI run read a rise of 59.9 MiB for 64).
    #[test]
    fn peak_rss_covers_a_large_allocation() {
        if rss_bytes().is_none() {
            return; // not Linux: nothing to check
        }
        let block = vec![1u8; 64 << 20];
        std::hint::black_box(&block);
        let now = rss_bytes().unwrap();
        let peak = peak_rss_bytes().unwrap();
        assert!(now >= 64 << 20, "resident {now} with a 64 MiB block");
        // The kernel's per-thread RSS counters are folded in lazily: two
        // readings a moment apart can disagree by a few hundred KiB
        // (a CI run read a peak 96 KiB below the resident size).
        let slack = 4 << 20;
        assert!(peak + slack >= now, "peak {peak} below resident {now}");
        assert!(peak >= 64 << 20, "peak {peak} below the 64 MiB block");
    }
}
