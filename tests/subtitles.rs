//! `guide` writes guidance.vtt and guidance.srt whose cues follow its
//! guidance lines (issue 22), and ffmpeg reads them back.

mod common;

use common::{fixture, run_os};
use std::ffi::OsStr;
use std::process::Command;

/// `HH:MM:SS,mmm` (or `.mmm`) in milliseconds.
fn ms(t: &str) -> u64 {
    let t = t.trim().replace(',', ".");
    let (hms, frac) = t.split_once('.').unwrap();
    let p: Vec<u64> = hms.split(':').map(|v| v.parse().unwrap()).collect();
    ((p[0] * 60 + p[1]) * 60 + p[2]) * 1000 + frac.parse::<u64>().unwrap()
}

/// The (start, end) of every cue in an SRT or VTT text.
fn cue_times(text: &str) -> Vec<(u64, u64)> {
    text.lines()
        .filter_map(|l| l.split_once(" --> "))
        .map(|(a, b)| (ms(a), ms(b)))
        .collect()
}

#[test]
fn cues_start_where_the_suggestion_changes_tile_the_run_and_ffmpeg_reads_them() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = run_os(&[
        OsStr::new("guide"),
        fixture("module_sweep.mp4").as_os_str(),
        OsStr::new("--out"),
        out.as_os_str(),
        OsStr::new("--png-every"),
        OsStr::new("0"),
        OsStr::new("-q"),
    ]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let lines: Vec<serde_json::Value> = std::fs::read_to_string(out.join("guidance.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 48);
    // A cue starts at the first line of each run of equal suggestions
    // (the fixture's plate is not read: no texts to split on).
    let mut starts = Vec::new();
    for (i, l) in lines.iter().enumerate() {
        if i == 0 || l["suggestion"] != lines[i - 1]["suggestion"] {
            starts.push(l["pts_ms"].as_f64().unwrap().round() as u64);
        }
    }
    let srt = std::fs::read_to_string(out.join("guidance.srt")).unwrap();
    let vtt = std::fs::read_to_string(out.join("guidance.vtt")).unwrap();
    assert!(vtt.starts_with("WEBVTT\n\n"));
    let srt_cues = cue_times(&srt);
    assert_eq!(srt_cues, cue_times(&vtt));
    assert_eq!(
        srt_cues.iter().map(|c| c.0).collect::<Vec<_>>(),
        starts,
        "{srt}"
    );
    for pair in srt_cues.windows(2) {
        assert_eq!(pair[0].1, pair[1].0, "cues tile the run: {srt}");
    }
    // The last cue holds for one frame interval after the last frame.
    let last = lines.last().unwrap()["pts_ms"].as_f64().unwrap();
    let end = srt_cues.last().unwrap().1 as f64;
    assert!(
        (end - (last + 1000.0 / 12.0)).abs() <= 1.0,
        "{end} vs {last}"
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(
        summary["outputs"]["subtitles"],
        serde_json::json!(["guidance.vtt", "guidance.srt"])
    );
    // ffmpeg parses the SRT and writes it back with the same cue times.
    let back = Command::new("ffmpeg")
        .args(["-v", "error", "-i"])
        .arg(out.join("guidance.srt"))
        .args(["-f", "srt", "-"])
        .output()
        .expect("ffmpeg runs (scripts/setup.sh installs it)");
    assert!(
        back.status.success(),
        "{}",
        String::from_utf8_lossy(&back.stderr)
    );
    assert_eq!(cue_times(&String::from_utf8_lossy(&back.stdout)), srt_cues);
    // The report plays the video with the track.
    let page = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(
        page.contains("<track kind=\"subtitles\" src=\"guidance.vtt\""),
        "{page:.400}"
    );
    assert!(page.contains("module_sweep.mp4"));
}
