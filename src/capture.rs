//! Captures what C libraries print on stderr themselves (libpng's default
//! error handler writes "libpng error: ..." before OpenCV sees the
//! failure), so the user gets one line of ours with that text in it.

use std::io::{Read, Seek, SeekFrom, Write};
use std::os::fd::FromRawFd;

/// Puts file descriptor 2 back when dropped, also when `f` panics.
struct Restore {
    saved: libc::c_int,
    tmp: *mut libc::FILE,
}

impl Drop for Restore {
    fn drop(&mut self) {
        // SAFETY: `saved` is our duplicate of the original stderr and `tmp`
        // a stream we opened; both are released exactly once, here.
        unsafe {
            libc::fflush(std::ptr::null_mut());
            libc::dup2(self.saved, 2);
            libc::close(self.saved);
            libc::fclose(self.tmp);
        }
    }
}

/// Runs `f` with stderr (fd 2) sent to an anonymous temporary file and
/// returns its result with what was written there (at most 4 KiB, lossy
/// UTF-8). Anything another thread prints meanwhile is captured too: use
/// it only where nothing else runs. Where the redirection cannot be set
/// up, `f` runs with stderr as it is and the text is empty.
pub fn capture_stderr<T>(f: impl FnOnce() -> T) -> (T, String) {
    let _ = std::io::stderr().flush();
    // SAFETY: plain libc calls on descriptors and a stream this function
    // owns; every failure path leaves fd 2 as it was.
    let (guard, tmp_fd) = unsafe {
        let tmp = libc::tmpfile();
        if tmp.is_null() {
            return (f(), String::new());
        }
        let tmp_fd = libc::fileno(tmp);
        let saved = libc::dup(2);
        if saved < 0 {
            libc::fclose(tmp);
            return (f(), String::new());
        }
        libc::fflush(std::ptr::null_mut());
        if libc::dup2(tmp_fd, 2) < 0 {
            libc::close(saved);
            libc::fclose(tmp);
            return (f(), String::new());
        }
        // Our own handle on the file, to read it back after the restore.
        (Restore { saved, tmp }, libc::dup(tmp_fd))
    };
    let out = f();
    drop(guard);
    let mut text = String::new();
    if tmp_fd >= 0 {
        // SAFETY: `tmp_fd` is a fresh duplicate that nothing else owns.
        let mut file = unsafe { std::fs::File::from_raw_fd(tmp_fd) };
        let mut bytes = Vec::new();
        if file.seek(SeekFrom::Start(0)).is_ok() {
            let _ = (&mut file).take(4096).read_to_end(&mut bytes);
        }
        text = String::from_utf8_lossy(&bytes).into_owned();
    }
    (out, text)
}

/// Captured text as one line: trimmed lines joined with "; ".
pub fn one_line(text: &str) -> String {
    text.lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join("; ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn captures_what_c_code_writes_to_fd_2_and_restores_it() {
        let (v, text) = capture_stderr(|| {
            let msg = b"libpng error: Not enough image data\n";
            // SAFETY: writing a valid buffer to fd 2.
            unsafe { libc::write(2, msg.as_ptr().cast(), msg.len()) };
            7
        });
        assert_eq!(v, 7);
        assert_eq!(one_line(&text), "libpng error: Not enough image data");
        // fd 2 is the original again: a second capture starts empty.
        let ((), again) = capture_stderr(|| ());
        assert!(again.is_empty());
    }
}
