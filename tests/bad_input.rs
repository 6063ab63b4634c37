//! Bad input, one test a case: every kind of broken, odd or hostile input
//! `guide` and `frame` can be handed, each with the documented exit code
//! (README "Exit codes"), one clear line on stderr, no panic, and nothing
//! that looks like a complete run left behind. Each case is declared with
//! [`case!`] and runs in its own temporary directory; inputs are all made
//! here (OpenCV's writers, raw bytes, and the `ffmpeg` binary that
//! scripts/setup.sh installs).
//!
//! `cargo test --test bad_input -- --nocapture` prints a table row
//! (`| input | exit | last stderr line |`) for what each case gave.

mod common;

use common::*;
use opencv::core::{self, Mat, Scalar};
use opencv::imgproc;
use opencv::prelude::*;
use opencv::videoio::{self, VideoWriter};
use serde_json::Value;
use std::ffi::{OsStr, OsString};
use std::os::unix::ffi::{OsStrExt, OsStringExt};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;
use Expect::{Custom, Fails, Partial, Succeeds};

/// What one case is handed: its own directory and a few good inputs.
struct Ctx {
    dir: PathBuf,
    /// 160x120, 10 frames at 10 fps, MPEG-4 in mp4.
    clip: PathBuf,
    /// 160x120 PNG with a module edge.
    png: PathBuf,
}

enum Expect {
    /// This exit code and this text in the one-line error.
    Fails(i32, &'static str),
    /// Exit 0, then this check of the output.
    Succeeds(fn(&Ctx, &Output)),
    /// Exit 5: summary says complete false; then this check.
    Partial(fn(&Ctx, &Output)),
    /// The check decides (environment-dependent cases); it must assert.
    Custom(fn(&Ctx, &Output)),
}

/// One bad-input test: `case! { NAME: "what is handed", args: |c| ..., expect: ... }`
/// is `#[test] fn NAME()` running the arguments `args` gives (in a fresh
/// [`Ctx`]) through the binary and checking [`check`]'s common rules and
/// `expect`.
macro_rules! case {
    ($name:ident: $kind:literal, args: $args:expr, expect: $expect:expr $(,)?) => {
        #[test]
        fn $name() {
            run_case($kind, $args, $expect);
        }
    };
}

/// The good inputs many cases share, made once per test process in
/// `CARGO_TARGET_TMPDIR/bad_input-shared-<pid>`. A static is never
/// dropped, so the folder outlives the process; the next run removes
/// those whose process is gone.
struct Shared {
    clip: PathBuf,
    png: PathBuf,
}

fn shared() -> &'static Shared {
    static SHARED: OnceLock<Shared> = OnceLock::new();
    SHARED.get_or_init(|| {
        let tmp = Path::new(env!("CARGO_TARGET_TMPDIR"));
        for entry in std::fs::read_dir(tmp).into_iter().flatten().flatten() {
            let name = entry.file_name();
            let Some(pid) = name
                .to_str()
                .and_then(|n| n.strip_prefix("bad_input-shared-"))
            else {
                continue;
            };
            if !Path::new("/proc").join(pid).exists() {
                let _ = std::fs::remove_dir_all(entry.path());
            }
        }
        let dir = tmp.join(format!("bad_input-shared-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let clip = mpeg4_clip(&dir.join("clip.mp4"), 10);
        let png = dir.join("face.png");
        write_image(&png, &face(160, 120));
        Shared { clip, png }
    })
}

fn os(parts: &[&dyn AsRef<OsStr>]) -> Vec<OsString> {
    parts.iter().map(|p| p.as_ref().to_os_string()).collect()
}

fn out_dir(c: &Ctx) -> PathBuf {
    c.dir.join("out")
}

/// `guide INPUT --out <case>/out -q` plus `extra`.
fn guide(c: &Ctx, input: &Path, extra: &[&str]) -> Vec<OsString> {
    let mut a = os(&[&"guide", &input, &"--out", &out_dir(c), &"-q"]);
    a.extend(extra.iter().map(OsString::from));
    a
}

fn frame(input: &Path, extra: &[&str]) -> Vec<OsString> {
    let mut a = os(&[&"frame", &input]);
    a.extend(extra.iter().map(OsString::from));
    a
}

fn ffmpeg(args: &[&str]) {
    let o = Command::new("ffmpeg")
        .args(["-v", "error", "-nostdin", "-y"])
        .args(args)
        .output()
        .expect("ffmpeg runs (scripts/setup.sh installs it)");
    assert!(
        o.status.success(),
        "ffmpeg {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// FFmpeg's test pattern: `frames` frames of `size` at 10 fps, then `enc`.
fn testsrc(path: &Path, size: &str, frames: u32, enc: &[&str]) -> PathBuf {
    let src = format!("testsrc=size={size}:rate=10");
    let n = frames.to_string();
    let mut a = vec!["-f", "lavfi", "-i", &src, "-frames:v", &n];
    a.extend_from_slice(enc);
    a.push(path.to_str().unwrap());
    ffmpeg(&a);
    path.to_path_buf()
}

/// MPEG-4 part 2 without B-frames, a keyframe every 10: one packet a frame.
fn mpeg4_clip(path: &Path, frames: u32) -> PathBuf {
    testsrc(
        path,
        "160x120",
        frames,
        &["-c:v", "mpeg4", "-g", "10", "-bf", "0", "-q:v", "4"],
    )
}

/// Where each frame of an MPEG-4 part 2 stream starts (VOP start codes).
fn vop_starts(bytes: &[u8]) -> Vec<usize> {
    bytes
        .windows(4)
        .enumerate()
        .filter(|(_, w)| *w == [0, 0, 1, 0xb6])
        .map(|(i, _)| i)
        .collect()
}

/// Overwrites frames `from..to` of an mp4 made by [`mpeg4_clip`] with
/// garbage, leaving the container's index (and so the packets) intact.
fn damage_frames(path: &Path, frames: u32, from: usize, to: usize) {
    let mut bytes = std::fs::read(path).unwrap();
    let starts = vop_starts(&bytes);
    assert_eq!(starts.len(), frames as usize, "one VOP per frame");
    // Keep each packet's first bytes and stop short of the next keyframe's
    // group-of-VOP header.
    let (a, b) = (starts[from] + 4, starts[to] - 16);
    let mut x = 0x2545_f491u32;
    for byte in &mut bytes[a..b] {
        x ^= x << 13;
        x ^= x >> 17;
        x ^= x << 5;
        *byte = (x >> 24) as u8;
    }
    std::fs::write(path, bytes).unwrap();
}

/// A PNG whose header says `w` x `h` but which holds (almost) no data.
fn png_header_only(path: &Path, w: u32, h: u32) -> PathBuf {
    fn crc32(bytes: &[u8]) -> u32 {
        let mut crc = !0u32;
        for &b in bytes {
            crc ^= b as u32;
            for _ in 0..8 {
                crc = (crc >> 1) ^ (0xedb8_8320 & (!(crc & 1)).wrapping_add(1));
            }
        }
        !crc
    }
    fn chunk(out: &mut Vec<u8>, kind: &[u8], data: &[u8]) {
        out.extend_from_slice(&(data.len() as u32).to_be_bytes());
        let mut body = kind.to_vec();
        body.extend_from_slice(data);
        out.extend_from_slice(&body);
        out.extend_from_slice(&crc32(&body).to_be_bytes());
    }
    let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut ihdr = Vec::new();
    ihdr.extend_from_slice(&w.to_be_bytes());
    ihdr.extend_from_slice(&h.to_be_bytes());
    ihdr.extend_from_slice(&[8, 2, 0, 0, 0]); // 8-bit RGB
    chunk(&mut png, b"IHDR", &ihdr);
    // A valid zlib stream of one empty stored block: far too little data.
    chunk(
        &mut png,
        b"IDAT",
        &[0x78, 0x01, 0x01, 0x00, 0x00, 0xff, 0xff, 0, 0, 0, 1],
    );
    chunk(&mut png, b"IEND", &[]);
    std::fs::write(path, png).unwrap();
    path.to_path_buf()
}

fn face(w: i32, h: i32) -> Mat {
    face_below_edge(w, h, (w / 10, h / 2), (w - w / 10, h / 2 - h / 20))
}

fn converted(img: &Mat, code: i32) -> Mat {
    let mut out = Mat::default();
    imgproc::cvt_color_def(img, &mut out, code).unwrap();
    out
}

fn scaled_16(img: &Mat) -> Mat {
    let mut out = Mat::default();
    img.convert_to(&mut out, core::CV_16U, 257.0, 0.0).unwrap();
    out
}

fn write(c: &Ctx, name: &str, img: &Mat) -> PathBuf {
    let p = c.dir.join(name);
    write_image(&p, img);
    p
}

fn uniform(w: i32, h: i32, typ: i32, v: f64) -> Mat {
    Mat::new_rows_cols_with_default(h, w, typ, Scalar::all(v)).unwrap()
}

fn noise(w: i32, h: i32) -> Mat {
    let mut m = uniform(w, h, core::CV_8UC3, 0.0);
    core::randu(&mut m, &Scalar::all(0.0), &Scalar::all(256.0)).unwrap();
    m
}

fn read_jsonl(path: &Path) -> Vec<Value> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| {
            assert!(!l.contains("NaN") && !l.contains("inf"), "{l}");
            let v: Value =
                serde_json::from_str(l).unwrap_or_else(|e| panic!("bad line ({e}): {l}"));
            assert_guidance_shape(&v);
            v
        })
        .collect()
}

fn summary(c: &Ctx) -> Value {
    let text = std::fs::read_to_string(out_dir(c).join("summary.json")).expect("summary.json");
    serde_json::from_str(&text).unwrap()
}

fn frames_of(lines: &[Value]) -> Vec<u64> {
    lines.iter().map(|l| l["frame"].as_u64().unwrap()).collect()
}

/// The stdout of `frame`: one valid, finite guidance line.
fn frame_line(o: &Output) -> Value {
    let text = String::from_utf8_lossy(&o.stdout);
    assert_eq!(text.lines().count(), 1, "{text}");
    assert!(!text.contains("NaN") && !text.contains("inf"), "{text}");
    let v = json(o);
    assert_guidance_shape(&v);
    v
}

fn frame_is_search(_: &Ctx, o: &Output) {
    assert_eq!(frame_line(o)["suggestion"], "search");
}

fn frame_is_valid(_: &Ctx, o: &Output) {
    frame_line(o);
}

/// Same answer as the 8-bit BGR picture `face.png` in the case directory.
fn frame_matches_8bit(c: &Ctx, o: &Output) {
    let v = frame_line(o);
    let reference = run_os(&[OsStr::new("frame"), c.dir.join("face.png").as_os_str()]);
    assert_eq!(reference.status.code(), Some(0));
    assert_eq!(v, frame_line(&reference));
    assert!(!v["rotation"].is_null(), "the edge is found: {v}");
}

/// A whole run: summary complete, a guidance line per frame.
fn guide_complete(c: &Ctx, frames: u64) -> Vec<Value> {
    let s = summary(c);
    assert_eq!(s["complete"], true, "{s}");
    assert_eq!(s["frames_analysed"], frames, "{s}");
    let lines = read_jsonl(&out_dir(c).join("guidance.jsonl"));
    assert_eq!(frames_of(&lines), (0..frames).collect::<Vec<_>>());
    lines
}

// ---- missing, not a file, empty, not a video/image -------------
case! {
    guide_missing_file: "missing video path",
    args: |c| guide(c, &c.dir.join("missing.mp4"), &[]),
    expect: Fails(3, "cannot read"),
}

case! {
    frame_missing_file: "missing image path",
    args: |c| frame(&c.dir.join("nope.png"), &[]),
    expect: Fails(3, "cannot read"),
}

case! {
    guide_directory_as_video: "directory as video",
    args: |c| guide(c, &c.dir, &[]),
    expect: Fails(3, "directory"),
}

case! {
    frame_directory_as_image: "directory as image",
    args: |c| frame(&c.dir, &[]),
    expect: Fails(3, "directory"),
}

case! {
    guide_zero_byte_mp4: "empty .mp4",
    args: |c| {
        let p = c.dir.join("empty.mp4");
        std::fs::write(&p, b"").unwrap();
        guide(c, &p, &[])
    },
    expect: Fails(3, "empty"),
}

case! {
    frame_zero_byte_png: "empty .png",
    args: |c| {
        let p = c.dir.join("empty.png");
        std::fs::write(&p, b"").unwrap();
        frame(&p, &[])
    },
    expect: Fails(3, "empty"),
}

case! {
    guide_text_file_named_mp4: "text file named .mp4",
    args: |c| {
        let p = c.dir.join("notes.mp4");
        std::fs::write(&p, "not a video at all\n".repeat(100)).unwrap();
        guide(c, &p, &[])
    },
    expect: Fails(3, "not a readable video"),
}

case! {
    frame_text_file_named_png: "text file named .png",
    args: |c| {
        let p = c.dir.join("notes.png");
        std::fs::write(&p, b"this is not an image\n").unwrap();
        frame(&p, &[])
    },
    expect: Fails(3, "not a readable image"),
}

case! {
    guide_zero_frame_video: "zero-frame video (OpenCV writer, no frame written)",
    args: |c| {
        let p = c.dir.join("zero.mp4");
        let mut w = VideoWriter::new_with_backend(
            p.to_str().unwrap(),
            videoio::CAP_FFMPEG,
            VideoWriter::fourcc('m', 'p', '4', 'v').unwrap(),
            10.0,
            core::Size::new(160, 120),
            true,
        )
        .unwrap();
        assert!(w.is_opened().unwrap());
        w.release().unwrap();
        assert!(p.exists());
        guide(c, &p, &[])
    },
    expect: Fails(3, "video"),
}

case! {
    guide_audio_only_file: "audio-only file (AAC in mp4)",
    args: |c| {
        let p = c.dir.join("audio.mp4");
        ffmpeg(&[
            "-f",
            "lavfi",
            "-i",
            "sine=frequency=440:duration=1",
            "-c:a",
            "aac",
            p.to_str().unwrap(),
        ]);
        guide(c, &p, &[])
    },
    expect: Fails(3, "no video stream"),
}

// ---- damaged streams --------------------------------------------
case! {
    guide_truncated_mp4_index_lost: "truncated mp4, cut at half (index at the end, lost)",
    args: |c| {
        let p = mpeg4_clip(&c.dir.join("cut.mp4"), 40);
        let bytes = std::fs::read(&p).unwrap();
        std::fs::write(&p, &bytes[..bytes.len() / 2]).unwrap();
        guide(c, &p, &[])
    },
    expect: Fails(3, "not a readable video"),
}

case! {
    guide_truncated_faststart_mp4_partial: "truncated mp4, cut at half (faststart: index kept)",
    args: |c| {
        let p = c.dir.join("faststart.mp4");
        testsrc(
            &p,
            "160x120",
            40,
            &["-c:v", "mpeg4", "-g", "10", "-movflags", "+faststart"],
        );
        let bytes = std::fs::read(&p).unwrap();
        std::fs::write(&p, &bytes[..bytes.len() / 2]).unwrap();
        guide(c, &p, &["--png-every", "0"])
    },
    expect: Partial(|c, _| {
        let s = summary(c);
        let lines = read_jsonl(&out_dir(c).join("guidance.jsonl"));
        let n = lines.len() as u64;
        assert!((10..40).contains(&n), "{n}");
        assert_eq!(frames_of(&lines), (0..n).collect::<Vec<_>>());
        let reason = s["incomplete_reason"].as_str().unwrap();
        assert!(
            reason.contains(&format!("stream ended after {n} of 40")),
            "{reason}"
        );
    }),
}

case! {
    guide_corrupt_frames_mid_stream_skipped: "bytes corrupted mid-stream (frames 22-24 of 40)",
    args: |c| {
        let p = mpeg4_clip(&c.dir.join("damaged.mp4"), 40);
        damage_frames(&p, 40, 22, 25);
        guide(c, &p, &["--png-every", "0"])
    },
    expect: Partial(|c, o| {
        let s = summary(c);
        let lines = read_jsonl(&out_dir(c).join("guidance.jsonl"));
        let frames = frames_of(&lines);
        // Every frame before the damage was analysed, in order.
        assert_eq!(frames[..22], (0..22).collect::<Vec<_>>()[..], "{frames:?}");
        // Decoding went on past the bad frames to the end, and the
        // frames after them keep their numbers (and times).
        let failures = s["decode_failures"].as_u64().unwrap();
        assert!((1..=3).contains(&failures), "{s}");
        assert_eq!(frames.len() as u64, 40 - failures, "{frames:?}");
        assert_eq!(*frames.last().unwrap(), 39);
        for l in &lines {
            let (f, pts) = (l["frame"].as_f64().unwrap(), l["pts_ms"].as_f64().unwrap());
            assert!((pts - f * 100.0).abs() < 1.0, "{l}");
        }
        assert_eq!(s["frames_analysed"].as_u64().unwrap(), 40 - failures);
        assert_eq!(s["frames_failed"], 0);
        let reason = s["incomplete_reason"].as_str().unwrap();
        assert!(reason.contains("unreadable frame(s) skipped"), "{reason}");
        assert!(stderr(o).contains("incomplete"), "{}", stderr(o));
    }),
}

case! {
    guide_corrupt_frames_past_failure_limit: "bytes corrupted over more frames than the limit (10-29 of 40)",
    args: |c| {
        let p = mpeg4_clip(&c.dir.join("wrecked.mp4"), 40);
        damage_frames(&p, 40, 10, 30);
        guide(c, &p, &["--png-every", "0"])
    },
    expect: Partial(|c, _| {
        // After MAX_CONSECUTIVE_FAILURES (8) unreadable frames the
        // stream is taken as ended: frames 0-9 are the run.
        assert_eq!(rovvision::video::MAX_CONSECUTIVE_FAILURES, 8);
        // (The first damaged frame may still decode, concealed.)
        let s = summary(c);
        let lines = read_jsonl(&out_dir(c).join("guidance.jsonl"));
        let frames = frames_of(&lines);
        let n = frames.len() as u64;
        assert!((10..=11).contains(&n), "{frames:?}");
        assert_eq!(frames, (0..n).collect::<Vec<_>>());
        let reason = s["incomplete_reason"].as_str().unwrap();
        let ended = format!("stream ended after {n} of 40");
        assert!(reason.contains(&ended), "{reason}");
    }),
}

// ---- frames smaller than the kernels ---------------------------
case! {
    guide_1x1_video: "1x1 video",
    args: |c| {
        let p = testsrc(&c.dir.join("one.mkv"), "1x1", 5, &["-c:v", "ffv1"]);
        guide(c, &p, &["--png-every", "1", "--video-out"])
    },
    expect: Succeeds(|c, _| {
        for l in guide_complete(c, 5) {
            assert_eq!(l["suggestion"], "search");
        }
        assert!(out_dir(c).join("frames/frame_000004.png").exists());
        assert!(out_dir(c).join("annotated.mp4").exists());
    }),
}

case! {
    guide_8x8_video: "8x8 video",
    args: |c| {
        let p = testsrc(&c.dir.join("eight.mkv"), "8x8", 5, &["-c:v", "ffv1"]);
        guide(c, &p, &["--png-every", "1", "--video-out"])
    },
    expect: Succeeds(|c, _| {
        guide_complete(c, 5);
        assert!(out_dir(c).join("annotated.mp4").exists());
    }),
}

case! {
    frame_1x1_image: "1x1 image",
    args: |c| {
        frame(
            &write(c, "one.png", &uniform(1, 1, core::CV_8UC3, 100.0)),
            &["--png", c.dir.join("one.annotated.png").to_str().unwrap()],
        )
    },
    expect: Succeeds(|c, o| {
        frame_is_search(c, o);
        assert!(c.dir.join("one.annotated.png").exists());
    }),
}

case! {
    frame_8x8_noise_image: "8x8 image (noise)",
    args: |c| frame(&write(c, "eight.png", &noise(8, 8)), &[]),
    expect: Succeeds(frame_is_valid),
}

case! {
    frame_1x300_and_300x1_images: "1x300 and 300x1 images",
    args: |c| {
        let wide = write(c, "wide.png", &noise(300, 1));
        let o = run_os(&[OsStr::new("frame"), wide.as_os_str()]);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        frame_line(&o);
        frame(&write(c, "tall.png", &noise(1, 300)), &[])
    },
    expect: Succeeds(frame_is_valid),
}

// ---- odd pixel formats ------------------------------------------
case! {
    guide_grey_ffv1_video: "grayscale video (FFV1 gray)",
    args: |c| {
        let p = testsrc(
            &c.dir.join("grey.mkv"),
            "160x120",
            10,
            &["-pix_fmt", "gray", "-c:v", "ffv1"],
        );
        guide(c, &p, &["--png-every", "5"])
    },
    expect: Succeeds(|c, _| {
        guide_complete(c, 10);
        assert_eq!(summary(c)["input"]["width"], 160);
    }),
}

case! {
    frame_grey_image: "grayscale image",
    args: |c| {
        write(c, "face.png", &face(160, 120));
        let grey = converted(&face(160, 120), imgproc::COLOR_BGR2GRAY);
        frame(&write(c, "grey.png", &grey), &[])
    },
    expect: Succeeds(frame_is_valid),
}

case! {
    frame_16bit_colour_png: "16-bit colour PNG",
    args: |c| {
        write(c, "face.png", &face(160, 120));
        frame(&write(c, "face16.png", &scaled_16(&face(160, 120))), &[])
    },
    expect: Succeeds(frame_matches_8bit),
}

case! {
    frame_16bit_grey_png: "16-bit grey PNG",
    args: |c| {
        let grey = converted(&face(160, 120), imgproc::COLOR_BGR2GRAY);
        frame(&write(c, "grey16.png", &scaled_16(&grey)), &[])
    },
    expect: Succeeds(frame_is_valid),
}

case! {
    frame_bgra_png: "4-channel (BGRA) PNG",
    args: |c| {
        write(c, "face.png", &face(160, 120));
        let bgra = converted(&face(160, 120), imgproc::COLOR_BGR2BGRA);
        frame(&write(c, "face4.png", &bgra), &[])
    },
    expect: Succeeds(frame_matches_8bit),
}

case! {
    frame_uniform_odd_formats: "uniform odd images (333x211 16-bit, BGRA, 8x8, grey)",
    args: |c| {
        for (name, img) in [
            ("u16.png", uniform(333, 211, core::CV_16UC3, 100.0)),
            ("u4.png", uniform(320, 240, core::CV_8UC4, 100.0)),
            ("u8x8.png", uniform(8, 8, core::CV_8UC3, 100.0)),
        ] {
            let o = run_os(&[OsStr::new("frame"), write(c, name, &img).as_os_str()]);
            assert_eq!(o.status.code(), Some(0), "{name}: {}", stderr(&o));
            assert_eq!(frame_line(&o)["suggestion"], "search", "{name}");
        }
        frame(
            &write(c, "u1.png", &uniform(320, 240, core::CV_8UC1, 100.0)),
            &[],
        )
    },
    expect: Succeeds(frame_is_search),
}

// ---- hostile headers ----------------------------------------------
case! {
    frame_png_header_100000x100000: "PNG header claiming 100000x100000",
    args: |c| {
        frame(
            &png_header_only(&c.dir.join("huge.png"), 100_000, 100_000),
            &[],
        )
    },
    expect: Fails(3, "too large to decode (100000x100000)"),
}

case! {
    frame_png_header_30000x30000_no_data: "PNG header claiming 30000x30000 (under the limit), no data",
    args: |c| {
        frame(
            &png_header_only(&c.dir.join("big.png"), 30_000, 30_000),
            &[],
        )
    },
    expect: Fails(3, "not a readable image"),
}

// ---- timing --------------------------------------------------------
case! {
    guide_variable_frame_rate_gap: "variable frame rate video (2 s gap after frame 9)",
    args: |c| {
        let p = c.dir.join("vfr.mp4");
        testsrc(
            &p,
            "160x120",
            20,
            &[
                "-vf",
                "setpts='if(lt(N,10),N,N+20)/10/TB'",
                "-fps_mode",
                "vfr",
                "-c:v",
                "mpeg4",
            ],
        );
        guide(c, &p, &["--png-every", "0"])
    },
    expect: Succeeds(|c, _| {
        let lines = guide_complete(c, 20);
        // Times are the decoder's, not frame number / mean fps.
        let pts: Vec<f64> = lines
            .iter()
            .map(|l| l["pts_ms"].as_f64().unwrap())
            .collect();
        assert!((pts[9] - 900.0).abs() < 1.0, "{pts:?}");
        assert!((pts[10] - 3000.0).abs() < 1.0, "{pts:?}");
        assert!(pts.windows(2).all(|w| w[1] > w[0]), "{pts:?}");
        // --start selects by those times.
        let again = c.dir.join("again");
        let input = c.dir.join("vfr.mp4");
        let o = run(&[
            "guide",
            input.to_str().unwrap(),
            "--out",
            again.to_str().unwrap(),
            "--start",
            "2.5",
            "-q",
            "--png-every",
            "0",
        ]);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        let later = read_jsonl(&again.join("guidance.jsonl"));
        assert_eq!(frames_of(&later), (10..20).collect::<Vec<_>>());
    }),
}

case! {
    guide_resolution_change_mid_stream: "resolution change mid-stream (MPEG-TS 160x120 then 96x64)",
    args: |c| {
        let a = testsrc(&c.dir.join("a.ts"), "160x120", 10, &["-c:v", "mpeg2video"]);
        let b = c.dir.join("b.ts");
        testsrc(
            &b,
            "96x64",
            10,
            &["-c:v", "mpeg2video", "-output_ts_offset", "1"],
        );
        let mut bytes = std::fs::read(&a).unwrap();
        bytes.extend(std::fs::read(&b).unwrap());
        let p = c.dir.join("ab.ts");
        std::fs::write(&p, bytes).unwrap();
        guide(c, &p, &["--png-every", "4", "--video-out"])
    },
    expect: Custom(|c, o| {
        // Complete, or partial for a frame lost at the splice: never
        // a crash, and every line analysed.
        let code = o.status.code();
        assert!(code == Some(0) || code == Some(5), "{}", stderr(o));
        let s = summary(c);
        assert_eq!(s["complete"], code == Some(0));
        let lines = read_jsonl(&out_dir(c).join("guidance.jsonl"));
        assert!(lines.len() >= 18, "{}", lines.len());
        assert!(out_dir(c).join("annotated.mp4").exists());
    }),
}

// ---- paths -------------------------------------------------------
case! {
    guide_non_utf8_input_and_output_paths: "non-UTF-8 input and output paths",
    args: |c| {
        let name = OsString::from_vec(b"caf\xe9 dive.mp4".to_vec());
        let p = c.dir.join(&name);
        std::fs::copy(&c.clip, &p).unwrap();
        let out = c.dir.join(OsStr::from_bytes(b"out\xff"));
        os(&[&"guide", &p, &"--out", &out, &"-q", &"--png-every", &"5"])
    },
    expect: Succeeds(|c, _| {
        let out = c.dir.join(OsStr::from_bytes(b"out\xff"));
        let text = std::fs::read_to_string(out.join("summary.json")).unwrap();
        let s: Value = serde_json::from_str(&text).unwrap();
        assert_eq!(s["complete"], true);
        assert_eq!(read_jsonl(&out.join("guidance.jsonl")).len(), 10);
        assert!(out.join("frames/frame_000005.png").exists());
    }),
}

case! {
    frame_non_utf8_missing_file: "non-UTF-8 missing image path",
    args: |c| frame(&c.dir.join(OsStr::from_bytes(b"nope\xff.png")), &[]),
    expect: Fails(3, "cannot read"),
}

case! {
    guide_out_is_regular_file: "output path is a regular file",
    args: |c| {
        let file = c.dir.join("a-file");
        std::fs::write(&file, b"x").unwrap();
        os(&[&"guide", &c.clip, &"--out", &file])
    },
    expect: Fails(4, "not a directory"),
}

case! {
    guide_out_under_regular_file: "output directory under a regular file",
    args: |c| {
        let file = c.dir.join("a-file");
        std::fs::write(&file, b"x").unwrap();
        os(&[&"guide", &c.clip, &"--out", &file.join("out")])
    },
    expect: Fails(4, "cannot create output directory"),
}

case! {
    guide_out_in_proc: "output directory in /proc (unwritable even for root)",
    args: |c| os(&[&"guide", &c.clip, &"--out", &"/proc/rovvision-out"]),
    expect: Fails(4, "cannot create"),
}

case! {
    guide_out_in_read_only_dir: "read-only output directory (chmod 555)",
    args: |c| {
        use std::os::unix::fs::PermissionsExt;
        let ro = c.dir.join("ro");
        std::fs::create_dir(&ro).unwrap();
        std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o555)).unwrap();
        os(&[&"guide", &c.clip, &"--out", &ro.join("out"), &"-q"])
    },
    expect: Custom(|c, o| {
        // chmod does not stop root: then the directory is in fact
        // writable and the run must succeed; otherwise exit 4.
        let ro = c.dir.join("ro");
        let writable = std::fs::write(ro.join("probe"), b"x").is_ok();
        if writable {
            assert_eq!(o.status.code(), Some(0), "{}", stderr(o));
            let text = std::fs::read_to_string(ro.join("out/summary.json")).unwrap();
            assert!(text.contains("\"complete\": true"));
        } else {
            assert_fails(o, 4, "cannot create output directory");
            assert!(!ro.join("out").exists());
        }
    }),
}

case! {
    frame_png_in_proc: "frame --png in /proc",
    args: |c| frame(&c.png, &["--png", "/proc/rovvision/out.png"]),
    expect: Fails(4, "cannot write"),
}

case! {
    frame_png_under_regular_file: "frame --png under a regular file",
    args: |c| {
        let file = c.dir.join("a-file");
        std::fs::write(&file, b"x").unwrap();
        let mut a = frame(&c.png, &["--png"]);
        a.push(file.join("x.png").into_os_string());
        a
    },
    expect: Fails(4, "cannot write"),
}

// ---- option values -------------------------------------------------
case! {
    guide_hfov_deg_zero: "--hfov-deg 0",
    args: |c| guide(c, &c.clip, &["--hfov-deg", "0"]),
    expect: Fails(2, "--hfov-deg must be in (0, 180)"),
}

case! {
    guide_hfov_deg_negative: "--hfov-deg -10",
    args: |c| guide(c, &c.clip, &["--hfov-deg", "-10"]),
    expect: Fails(2, "--hfov-deg must be in (0, 180)"),
}

case! {
    frame_hfov_deg_180: "--hfov-deg 180 (frame)",
    args: |c| frame(&c.png, &["--hfov-deg", "180"]),
    expect: Fails(2, "--hfov-deg"),
}

case! {
    guide_hfov_deg_200: "--hfov-deg 200",
    args: |c| guide(c, &c.clip, &["--hfov-deg", "200"]),
    expect: Fails(2, "--hfov-deg"),
}

case! {
    guide_hfov_deg_nan: "--hfov-deg nan",
    args: |c| guide(c, &c.clip, &["--hfov-deg", "nan"]),
    expect: Fails(2, "--hfov-deg"),
}

case! {
    guide_tilt_deg_zero: "--tilt-deg 0",
    args: |c| guide(c, &c.clip, &["--tilt-deg", "0"]),
    expect: Fails(2, "--tilt-deg must be in (0, 90)"),
}

case! {
    frame_tilt_deg_90: "--tilt-deg 90 (frame)",
    args: |c| frame(&c.png, &["--tilt-deg", "90"]),
    expect: Fails(2, "--tilt-deg"),
}

case! {
    frame_tilt_deg_negative: "--tilt-deg -5 (frame)",
    args: |c| frame(&c.png, &["--tilt-deg", "-5"]),
    expect: Fails(2, "--tilt-deg"),
}

case! {
    guide_tilt_deg_not_a_number: "--tilt-deg abc",
    args: |c| guide(c, &c.clip, &["--tilt-deg", "abc"]),
    expect: Fails(2, "'abc' for '--tilt-deg"),
}

case! {
    guide_stride_zero: "--stride 0",
    args: |c| guide(c, &c.clip, &["--stride", "0"]),
    expect: Fails(2, "--stride"),
}

case! {
    guide_stride_negative: "--stride -1",
    args: |c| guide(c, &c.clip, &["--stride", "-1"]),
    expect: Fails(2, "--stride"),
}

case! {
    guide_stride_fractional: "--stride 1.5",
    args: |c| guide(c, &c.clip, &["--stride", "1.5"]),
    expect: Fails(2, "whole number"),
}

case! {
    guide_start_negative: "--start -3",
    args: |c| guide(c, &c.clip, &["--start", "-3"]),
    expect: Fails(2, "--start"),
}

case! {
    guide_end_before_start: "--end before --start",
    args: |c| guide(c, &c.clip, &["--start", "2", "--end", "1"]),
    expect: Fails(2, "before --start"),
}

case! {
    guide_analysis_height_too_small: "--analysis-height 10",
    args: |c| guide(c, &c.clip, &["--analysis-height", "10"]),
    expect: Fails(2, "--analysis-height must be 0 (native) or at least 64"),
}

case! {
    frame_label_height_too_small: "--label-height 10 (frame)",
    args: |c| frame(&c.png, &["--label-height", "10"]),
    expect: Fails(2, "--label-height"),
}

case! {
    frame_camera_height_negative: "--camera-height-m -1 (frame)",
    args: |c| frame(&c.png, &["--camera-height-m", "-1"]),
    expect: Fails(2, "--camera-height-m"),
}

case! {
    frame_hough_votes_nan: "--hough-votes nan (frame)",
    args: |c| frame(&c.png, &["--hough-votes", "nan"]),
    expect: Fails(2, "--hough-votes"),
}

case! {
    guide_threads_zero: "--threads 0",
    args: |c| guide(c, &c.clip, &["--threads", "0"]),
    expect: Fails(2, "--threads"),
}

case! {
    guide_unknown_option: "unknown option",
    args: |c| guide(c, &c.clip, &["--bogus"]),
    expect: Fails(2, "unexpected argument '--bogus'"),
}

case! {
    guide_missing_video_argument: "missing VIDEO argument",
    args: |_| os(&[&"guide"]),
    expect: Fails(2, "<VIDEO>"),
}

// ---- degenerate content -------------------------------------------
case! {
    frame_flat_grey_image: "flat grey image (no structure)",
    args: |c| {
        frame(
            &write(c, "flat.png", &uniform(640, 480, core::CV_8UC3, 128.0)),
            &[],
        )
    },
    expect: Succeeds(|_, o| {
        let v = frame_line(o);
        assert_eq!(v["suggestion"], "search");
        assert!(v["rotation"].is_null() && v["maneuver"].is_null());
        assert!(v["translation"].is_null() && v["vanishing_point"].is_null());
        assert_eq!(v["labels"].as_array().unwrap().len(), 0);
        assert_eq!(v["lines"]["merged"], 0);
    }),
}

case! {
    frame_flat_water_image: "flat water-coloured image",
    args: |c| {
        let img = Mat::new_rows_cols_with_default(
            480,
            640,
            core::CV_8UC3,
            Scalar::new(120.0, 90.0, 20.0, 0.0),
        )
        .unwrap();
        frame(&write(c, "water.png", &img), &[])
    },
    expect: Succeeds(|_, o| {
        let v = frame_line(o);
        assert_eq!(v["suggestion"], "search");
        assert!(v["rotation"].is_null() && v["maneuver"].is_null());
        assert!(v["translation"].is_null() && v["vanishing_point"].is_null());
        assert_eq!(v["labels"].as_array().unwrap().len(), 0);
    }),
}

case! {
    frame_exactly_parallel_vertical_lines: "exactly parallel vertical lines",
    args: |c| {
        let mut img = Mat::new_rows_cols_with_default(
            480,
            640,
            core::CV_8UC3,
            Scalar::new(120.0, 90.0, 20.0, 0.0),
        )
        .unwrap();
        for x in [150, 450] {
            imgproc::rectangle(
                &mut img,
                core::Rect::new(x, 0, 40, 480),
                Scalar::new(150.0, 170.0, 180.0, 0.0),
                -1,
                imgproc::LINE_8,
                0,
            )
            .unwrap();
        }
        frame(&write(c, "parallel.png", &img), &[])
    },
    expect: Succeeds(|_, o| {
        let v = frame_line(o);
        let verticals: u64 = v["lines"]["by_class"].as_array().unwrap()[3..]
            .iter()
            .map(|x| x.as_u64().unwrap())
            .sum();
        assert!(verticals >= 2, "{v}");
        assert!(v["vanishing_point"].is_null(), "{v}");
    }),
}

/// What every case must show, whatever it expects.
fn check_common(c: &Ctx, args: &[OsString], o: &Output) {
    let err = stderr(o);
    assert!(!err.contains("panicked"), "panic: {err}");
    for line in err.lines() {
        assert!(
            line.starts_with("rovvision: "),
            "foreign stderr line: {err}"
        );
    }
    if args.first().map(|a| a == "guide").unwrap_or(false) {
        let out = args
            .iter()
            .position(|a| a == "--out")
            .map(|i| PathBuf::from(&args[i + 1]))
            .unwrap_or_else(|| out_dir(c));
        // Only a successful run leaves a summary that says complete.
        if let Ok(text) = std::fs::read_to_string(out.join("summary.json")) {
            let s: Value = serde_json::from_str(&text).expect("summary is JSON");
            assert_eq!(s["complete"], o.status.code() == Some(0), "{s}");
            assert_eq!(s["incomplete_reason"].is_null(), o.status.code() == Some(0));
        }
        if out.join("guidance.jsonl").exists() {
            read_jsonl(&out.join("guidance.jsonl"));
        }
    }
}

fn check(expect: &Expect, c: &Ctx, args: &[OsString], o: &Output) {
    check_common(c, args, o);
    match expect {
        Expect::Fails(code, needle) => {
            assert_fails(o, *code, needle);
            assert!(o.stdout.is_empty(), "stdout on failure");
            assert!(!out_dir(c).join("summary.json").exists());
        }
        Expect::Succeeds(f) => {
            assert_eq!(o.status.code(), Some(0), "{}", stderr(o));
            f(c, o);
        }
        Expect::Partial(f) => {
            assert_eq!(o.status.code(), Some(5), "{}", stderr(o));
            let s = summary(c);
            assert_eq!(s["complete"], false);
            assert!(!s["incomplete_reason"].as_str().unwrap().is_empty());
            f(c, o);
        }
        Expect::Custom(f) => f(c, o),
    }
}

/// One case: a fresh directory, the shared inputs, the arguments `args`
/// makes, one run of the binary, a table row on stdout, then [`check`].
fn run_case(kind: &str, args: fn(&Ctx) -> Vec<OsString>, expect: Expect) {
    let dir = tempfile::tempdir().unwrap();
    let s = shared();
    let c = Ctx {
        dir: dir.path().to_path_buf(),
        clip: s.clip.clone(),
        png: s.png.clone(),
    };
    let args = args(&c);
    let refs: Vec<&OsStr> = args.iter().map(|a| a.as_os_str()).collect();
    let o = run_os(&refs);
    println!(
        "| {kind} | {} | {} |",
        o.status.code().map_or("signal".into(), |c| c.to_string()),
        stderr(&o).lines().last().unwrap_or("")
    );
    check(&expect, &c, &args, &o);
}
