//! Live sources (issue 22), over loopback only: a pipe on stdin, UDP and
//! TCP streams served by `ffmpeg` on 127.0.0.1, a stream that stalls, a
//! source that never sends, a reader that closes stdout early.

mod common;

use common::{bin, fixture};
use std::io::{BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// The fixture as H.264 in MPEG-TS with a key frame every second: what an
/// ROV's encoder streams (a receiver joining late needs key frames).
fn transport_stream(dir: &Path) -> PathBuf {
    let ts = dir.join("dive.ts");
    let o = Command::new("ffmpeg")
        .args(["-v", "error", "-y", "-i"])
        .arg(fixture("module_sweep.mp4"))
        .args([
            "-c:v",
            "libx264",
            "-preset",
            "ultrafast",
            "-g",
            "12",
            "-f",
            "mpegts",
        ])
        .arg(&ts)
        .output()
        .expect("ffmpeg runs (scripts/setup.sh installs it)");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    ts
}

/// A port on 127.0.0.1 that nothing listens on now.
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// `ffmpeg -re` sending `ts` at its own pace to `url`.
fn serve(ts: &Path, url: &str, listen: bool) -> Child {
    let mut cmd = Command::new("ffmpeg");
    cmd.args(["-v", "error", "-re", "-i"])
        .arg(ts)
        .args(["-c", "copy", "-f", "mpegts"]);
    if listen {
        cmd.args(["-listen", "1"]);
    }
    cmd.arg(url)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("ffmpeg runs")
}

/// `rovvision guide ARGS [--out OUT]` as a child, its stdout and stderr
/// piped, and its stdin too when `stdin` (else none).
fn spawn_guide(args: &[&str], out: Option<&Path>, stdin: bool) -> Child {
    let mut cmd = Command::new(bin());
    cmd.arg("guide").args(args);
    if let Some(out) = out {
        cmd.arg("--out").arg(out);
    }
    cmd.stdin(if stdin { Stdio::piped() } else { Stdio::null() })
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Ends a sender that may still be sending.
fn stop(mut sender: Child) {
    let _ = sender.kill();
    let _ = sender.wait();
}

/// Waits for `child` at most `limit`; kills it past that and fails.
fn wait_output(mut child: Child, limit: Duration) -> Output {
    let start = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            return child.wait_with_output().unwrap();
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let o = child.wait_with_output().unwrap();
            panic!(
                "rovvision still running after {limit:?}; stderr: {}",
                String::from_utf8_lossy(&o.stderr)
            );
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

/// The one JSON line `--out -` leaves on stderr.
fn stderr_summary(o: &Output) -> serde_json::Value {
    let text = String::from_utf8_lossy(&o.stderr);
    let line = text
        .lines()
        .find(|l| l.starts_with('{'))
        .unwrap_or_else(|| panic!("no summary line on stderr: {text}"));
    serde_json::from_str(line).unwrap()
}

fn frames_of(stdout: &[u8]) -> Vec<u64> {
    String::from_utf8_lossy(stdout)
        .lines()
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).expect("each line is JSON");
            v["frame"].as_u64().unwrap()
        })
        .collect()
}

#[test]
fn a_pipe_on_stdin_gives_every_frame_on_stdout_with_no_drop_and_writes_no_files() {
    let dir = tempfile::tempdir().unwrap();
    let ts = transport_stream(dir.path());
    let mut child = Command::new(bin())
        .current_dir(dir.path())
        .args(["guide", "-", "--out", "-", "--no-drop", "--threads", "2"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let bytes = std::fs::read(&ts).unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let feeder = std::thread::spawn(move || {
        stdin.write_all(&bytes).unwrap();
    });
    let o = wait_output(child, Duration::from_secs(60));
    feeder.join().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(frames_of(&o.stdout), (0..48).collect::<Vec<_>>());
    let s = stderr_summary(&o);
    assert_eq!(s["ended_by"], "end_of_stream");
    assert_eq!(s["frames_dropped"], 0);
    assert_eq!(s["input"]["live"], true);
    assert_eq!(s["outputs"]["guidance"], "-");
    assert!(s["latency"]["median_ms"].as_f64().unwrap() > 0.0);
    // Nothing but the stream we made is in the folder.
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names, vec![std::ffi::OsString::from("dive.ts")]);
}

#[test]
fn a_udp_stream_is_read_live_and_ends_cleanly_when_it_stops_sending() {
    let dir = tempfile::tempdir().unwrap();
    let ts = transport_stream(dir.path());
    let port = free_port();
    let url = format!("udp://127.0.0.1:{port}");
    let out = dir.path().join("out");
    let child = spawn_guide(&[&url, "--stall-timeout", "1.5", "-q"], Some(&out), false);
    // UDP has no connection: the receiver is up before the sender starts.
    std::thread::sleep(Duration::from_millis(300));
    let sender = serve(&ts, &format!("{url}?pkt_size=1316"), false);
    let o = wait_output(child, Duration::from_secs(40));
    stop(sender);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = summary(&out);
    assert_eq!(s["ended_by"], "stall");
    assert_eq!(s["complete"], true);
    let analysed = s["frames_analysed"].as_u64().unwrap();
    // A UDP receiver may lose the first packets and drop a burst at the
    // start; most of the 48 frames arrive.
    assert!(analysed >= 10, "{s}");
    let lines = std::fs::read_to_string(out.join("guidance.jsonl")).unwrap();
    assert_eq!(lines.lines().count() as u64, analysed);
    assert!(
        analysed + s["frames_dropped"].as_u64().unwrap() <= 48,
        "{s}"
    );
}

#[test]
fn a_tcp_stream_ends_with_its_sender_and_duration_ends_a_live_run() {
    let dir = tempfile::tempdir().unwrap();
    let ts = transport_stream(dir.path());
    let port = free_port();
    let url = format!("tcp://127.0.0.1:{port}");
    let mut sender = serve(&ts, &format!("{url}?listen=1"), false);
    std::thread::sleep(Duration::from_millis(500));
    let out = dir.path().join("tcp");
    let child = spawn_guide(&[&url, "-q"], Some(&out), false);
    let o = wait_output(child, Duration::from_secs(40));
    let _ = sender.wait();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = summary(&out);
    assert_eq!(s["ended_by"], "end_of_stream", "{s}");
    assert!(s["frames_analysed"].as_u64().unwrap() >= 20, "{s}");

    // The same stream again, cut by --duration (wall clock on a live source).
    let port = free_port();
    let url = format!("tcp://127.0.0.1:{port}");
    let sender = serve(&ts, &format!("{url}?listen=1"), false);
    std::thread::sleep(Duration::from_millis(500));
    let out = dir.path().join("duration");
    let child = spawn_guide(&[&url, "-q", "--duration", "1"], Some(&out), false);
    let o = wait_output(child, Duration::from_secs(40));
    stop(sender);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = summary(&out);
    assert_eq!(s["ended_by"], "duration", "{s}");
    assert!(s["frames_analysed"].as_u64().unwrap() < 48, "{s}");
}

#[test]
fn a_pipe_that_stalls_ends_the_run_after_the_stall_timeout() {
    let dir = tempfile::tempdir().unwrap();
    let ts = transport_stream(dir.path());
    let out = dir.path().join("out");
    let mut child = spawn_guide(&["-", "--stall-timeout", "1", "-q"], Some(&out), true);
    // Half the stream, then silence with the pipe held open.
    let bytes = std::fs::read(&ts).unwrap();
    let mut stdin = child.stdin.take().unwrap();
    stdin.write_all(&bytes[..bytes.len() * 2 / 3]).unwrap();
    stdin.flush().unwrap();
    let start = Instant::now();
    let o = wait_output(child, Duration::from_secs(30));
    let waited = start.elapsed();
    drop(stdin);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = summary(&out);
    assert_eq!(s["ended_by"], "stall", "{s}");
    assert!(s["frames_analysed"].as_u64().unwrap() > 0, "{s}");
    assert!(waited < Duration::from_secs(20), "{waited:?}");
}

#[test]
fn a_reader_that_closes_stdout_early_ends_the_run_quietly() {
    let dir = tempfile::tempdir().unwrap();
    let ts = transport_stream(dir.path());
    let mut child = spawn_guide(&["-", "--out", "-", "--no-drop"], None, true);
    let bytes = std::fs::read(&ts).unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let feeder = std::thread::spawn(move || {
        // The pipe may close under us once rovvision has gone.
        let _ = stdin.write_all(&bytes);
    });
    let mut reader = BufReader::new(child.stdout.take().unwrap());
    let mut first = String::new();
    reader.read_line(&mut first).unwrap();
    assert!(first.starts_with("{\"frame\":0,"), "{first}");
    drop(reader);
    let o = wait_output(child, Duration::from_secs(60));
    feeder.join().unwrap();
    assert_eq!(o.status.code(), Some(0));
    let mut err = String::new();
    (&o.stderr[..]).read_to_string(&mut err).unwrap();
    assert!(err.is_empty(), "quiet on a closed stdout, got: {err}");
}

#[test]
fn a_live_source_that_never_sends_is_an_input_error_after_the_timeout() {
    let port = free_port();
    let start = Instant::now();
    let url = format!("udp://127.0.0.1:{port}");
    let child = spawn_guide(&[&url, "--stall-timeout", "1", "--out", "-"], None, false);
    let o = wait_output(child, Duration::from_secs(30));
    assert_eq!(
        o.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("rovvision: error:"), "{err}");
    assert!(start.elapsed() < Duration::from_secs(20));
}

#[test]
fn out_dash_refuses_options_that_write_files() {
    let o = common::run(&["guide", "-", "--out", "-", "--video-out"]);
    common::assert_fails(&o, 2, "--video-out");
}

#[test]
fn an_rtp_stream_is_read_through_its_sdp_file() {
    let dir = tempfile::tempdir().unwrap();
    let ts = transport_stream(dir.path());
    let sdp = dir.path().join("dive.sdp");
    let port = free_port();
    let sender = Command::new("ffmpeg")
        .args(["-v", "error", "-re", "-i"])
        .arg(&ts)
        .args(["-c", "copy", "-an", "-f", "rtp", "-sdp_file"])
        .arg(&sdp)
        .arg(format!("rtp://127.0.0.1:{port}"))
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("ffmpeg runs");
    let start = Instant::now();
    while !sdp.exists() && start.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(20));
    }
    let out = dir.path().join("out");
    let child = spawn_guide(
        &[sdp.to_str().unwrap(), "--stall-timeout", "1.5", "-q"],
        Some(&out),
        false,
    );
    let o = wait_output(child, Duration::from_secs(40));
    stop(sender);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = summary(&out);
    assert_eq!(s["ended_by"], "stall", "{s}");
    assert!(s["frames_analysed"].as_u64().unwrap() >= 10, "{s}");
}

#[test]
fn ctrl_c_ends_a_live_run_cleanly_with_its_lines_written() {
    let dir = tempfile::tempdir().unwrap();
    let ts = transport_stream(dir.path());
    let port = free_port();
    let url = format!("udp://127.0.0.1:{port}");
    let out = dir.path().join("out");
    let child = spawn_guide(&[&url, "-q"], Some(&out), false);
    std::thread::sleep(Duration::from_millis(300));
    let sender = serve(&ts, &format!("{url}?pkt_size=1316"), false);
    // Wait for guidance to flow, then Ctrl-C while the stream still runs.
    let lines = out.join("guidance.jsonl");
    let start = Instant::now();
    while std::fs::read_to_string(&lines).map_or(0, |t| t.lines().count()) < 3 {
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "no guidance came"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    // SAFETY: sending a signal to our own child process.
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let o = wait_output(child, Duration::from_secs(20));
    stop(sender);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let s = summary(&out);
    assert_eq!(s["ended_by"], "interrupt", "{s}");
    assert_eq!(s["complete"], true);
    assert_eq!(s["interrupted"], true);
    let written = std::fs::read_to_string(&lines).unwrap().lines().count() as u64;
    assert_eq!(written, s["frames_analysed"].as_u64().unwrap());
}

#[test]
fn an_mp4_with_its_index_at_the_end_through_a_pipe_is_an_input_error_that_says_what_to_send() {
    let mut child = spawn_guide(&["-", "--out", "-"], None, true);
    let bytes = std::fs::read(fixture("module_sweep.mp4")).unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let feeder = std::thread::spawn(move || {
        let _ = stdin.write_all(&bytes);
    });
    let o = wait_output(child, Duration::from_secs(30));
    feeder.join().unwrap();
    assert_eq!(o.status.code(), Some(3));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.contains("faststart") && err.contains("MPEG-TS"),
        "{err}"
    );
    assert!(o.stdout.is_empty());
}
