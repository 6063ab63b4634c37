//! SIGINT / SIGTERM during `guide`: the frames before it are analysed and
//! written as valid JSON, the summary says the run was interrupted, and
//! the exit code is 128 + the signal.

mod common;

use common::*;
use serde_json::Value;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn interrupt_after_some_frames(signal: i32, expected_code: i32) {
    let dir = tempfile::tempdir().unwrap();
    let clip = dir.path().join("long.mp4");
    looped_fixture(&clip, 12);
    let out = dir.path().join("out");
    let mut child = Command::new(bin())
        .args([
            "guide",
            clip.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .args(["--png-every", "0", "-q", "--threads", "2"])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let jsonl = out.join("guidance.jsonl");
    let started = Instant::now();
    // Wait until some frames are written, so the interruption is mid-run.
    loop {
        let lines = std::fs::read_to_string(&jsonl)
            .map(|t| t.lines().count())
            .unwrap_or(0);
        if lines >= 5 {
            break;
        }
        assert!(started.elapsed() < Duration::from_secs(120), "no progress");
        assert!(
            child.try_wait().unwrap().is_none(),
            "finished before the signal"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    unsafe { libc::kill(child.id() as i32, signal) };
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(expected_code), "stderr: {err}");
    assert!(!err.contains("panicked"), "{err}");

    let text = std::fs::read_to_string(&jsonl).unwrap();
    let lines: Vec<Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("bad line ({e}): {l}")))
        .collect();
    assert!(text.ends_with('\n'), "last line is complete");
    let frames: Vec<u64> = lines.iter().map(|l| l["frame"].as_u64().unwrap()).collect();
    assert_eq!(
        frames,
        (0..frames.len() as u64).collect::<Vec<_>>(),
        "no frame lost"
    );
    assert!(frames.len() < 12 * 48, "the run stopped early");

    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["complete"], false);
    assert_eq!(summary["interrupted"], true);
    assert_eq!(summary["frames_analysed"], frames.len() as u64);
    let reason = summary["incomplete_reason"].as_str().unwrap();
    assert!(reason.contains("interrupted"), "{reason}");
}

#[test]
fn sigint_finishes_frames_in_flight_and_exits_130() {
    interrupt_after_some_frames(libc::SIGINT, 130);
}

#[test]
fn sigterm_finishes_frames_in_flight_and_exits_143() {
    interrupt_after_some_frames(libc::SIGTERM, 143);
}
