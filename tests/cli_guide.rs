//! `rovvision guide` end to end on the bundled fixture clip; its errors are in tests/bad_input.rs.

mod common;

use common::*;
use serde_json::Value;
use std::path::Path;

fn read_jsonl(path: &Path) -> Vec<Value> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("bad line ({e}): {l}")))
        .collect()
}

fn truth() -> Vec<Value> {
    read_jsonl(&fixture("module_sweep.gt.jsonl"))
}

#[test]
fn fixture_clip_gives_right_guidance_every_frame() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("review");
    let o = run(&[
        "guide",
        fixture("module_sweep.mp4").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--png-every",
        "10",
        "-q",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let lines = read_jsonl(&out.join("guidance.jsonl"));
    let gt = truth();
    assert_eq!(lines.len(), gt.len());
    let mut prev_pts = -1.0;
    let (mut psi_checked, mut turn_checked, mut sway_checked) = (0, 0, 0);
    for (i, v) in lines.iter().enumerate() {
        assert_guidance_shape(v);
        assert_eq!(v["frame"].as_u64().unwrap(), i as u64);
        let pts = v["pts_ms"].as_f64().unwrap();
        assert!(pts > prev_pts, "pts must increase: {pts} after {prev_pts}");
        prev_pts = pts;
        let g = &gt[i];
        let true_psi = g["psi_deg"].as_f64().unwrap();
        let r = &v["rotation"];
        assert!(!r.is_null(), "frame {i}: no rotation");
        let psi = r["psi_deg"].as_f64().unwrap();
        assert!(
            (psi - true_psi).abs() < 0.5,
            "frame {i}: psi {psi} truth {true_psi}"
        );
        psi_checked += 1;
        if true_psi.abs() >= 3.0 {
            let want = if true_psi > 0.0 {
                "rotate_left"
            } else {
                "rotate_right"
            };
            assert_eq!(v["suggestion"], want, "frame {i}");
            turn_checked += 1;
        }
        let lateral = g["lateral_m"].as_f64().unwrap();
        if true_psi.abs() < 1.0 && lateral.abs() >= 0.25 {
            let want = if lateral > 0.0 {
                "move_right"
            } else {
                "move_left"
            };
            assert_eq!(v["suggestion"], want, "frame {i}: lateral {lateral}");
            sway_checked += 1;
        }
        // The label plate is found, overlapping its true box.
        let want = g["labels"].as_array().unwrap();
        if let Some(t) = want.first() {
            let iou = v["labels"]
                .as_array()
                .unwrap()
                .iter()
                .map(|l| iou(&l["bbox"], t))
                .fold(0.0, f64::max);
            assert!(
                iou >= 0.3,
                "frame {i}: label IoU {iou}: {} vs {t}",
                v["labels"]
            );
        }
    }
    assert!(
        psi_checked == 48 && turn_checked >= 12 && sway_checked >= 8,
        "{psi_checked} {turn_checked} {sway_checked}"
    );

    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["complete"], true);
    assert_eq!(summary["frames_analysed"], 48);
    assert_eq!(summary["frames_failed"], 0);
    assert_eq!(summary["input"]["width"], 1280);
    assert_eq!(summary["input"]["height"], 720);
    let total: u64 = summary["suggestions"]
        .as_object()
        .unwrap()
        .values()
        .map(|v| v.as_u64().unwrap())
        .sum();
    assert_eq!(total, 48);
    let frames = summary["outputs"]["frames"].as_array().unwrap();
    assert_eq!(frames.len(), 5, "frames 0, 10, 20, 30, 40");
    for f in frames {
        let png = image::open(out.join(f.as_str().unwrap())).unwrap();
        assert_eq!((png.width(), png.height()), (1280, 720));
    }
    // No temporary files are left behind.
    for e in std::fs::read_dir(&out).unwrap() {
        let name = e.unwrap().file_name().to_string_lossy().into_owned();
        assert!(
            !name.contains(".tmp") && !name.contains("partial"),
            "left over: {name}"
        );
    }
}

fn iou(a: &Value, b: &Value) -> f64 {
    let f = |v: &Value| -> [f64; 4] {
        let a = v.as_array().unwrap();
        [0, 1, 2, 3].map(|i| a[i].as_f64().unwrap())
    };
    let (a, b) = (f(a), f(b));
    let ix = (a[0] + a[2]).min(b[0] + b[2]) - a[0].max(b[0]);
    let iy = (a[1] + a[3]).min(b[1] + b[3]) - a[1].max(b[1]);
    if ix <= 0.0 || iy <= 0.0 {
        return 0.0;
    }
    let inter = ix * iy;
    inter / (a[2] * a[3] + b[2] * b[3] - inter)
}

#[test]
fn stride_and_time_range_select_frames_by_decoder_time() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r");
    // 12 fps: 1.0 s .. 2.0 s holds frames 12..=24; every 4th of those.
    let o = run(&[
        "guide",
        fixture("module_sweep.mp4").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--start",
        "1.0",
        "--end",
        "2.0",
        "--stride",
        "4",
        "--png-every",
        "0",
        "-q",
        "--video-out",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let lines = read_jsonl(&out.join("guidance.jsonl"));
    let frames: Vec<u64> = lines.iter().map(|v| v["frame"].as_u64().unwrap()).collect();
    assert_eq!(frames, vec![12, 16, 20, 24]);
    for v in &lines {
        let pts = v["pts_ms"].as_f64().unwrap();
        let expected = v["frame"].as_f64().unwrap() * 1000.0 / 12.0;
        assert!((pts - expected).abs() < 1.0, "pts {pts} vs {expected}");
    }
    assert!(std::fs::read_dir(out.join("frames"))
        .unwrap()
        .next()
        .is_none());
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["complete"], true, "{summary}");
    assert_eq!(summary["outputs"]["video"], "annotated.mp4");
    assert!(std::fs::metadata(out.join("annotated.mp4")).unwrap().len() > 1000);
}

#[test]
fn rerun_replaces_the_old_summary() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(
        out.join("summary.json"),
        b"{\"complete\": true, \"stale\": true}",
    )
    .unwrap();
    let o = run(&[
        "guide",
        fixture("module_sweep.mp4").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--end",
        "0.2",
        "--png-every",
        "0",
        "-q",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert!(summary.get("stale").is_none());
    assert_eq!(summary["frames_analysed"], 3);
}

#[test]
fn help_explains_the_options() {
    let o = run(&["guide", "--help"]);
    assert_eq!(o.status.code(), Some(0));
    let text = String::from_utf8_lossy(&o.stdout);
    for flag in [
        "--out",
        "--stride",
        "--start",
        "--end",
        "--hfov-deg",
        "--tilt-deg",
        "--yaw-tolerance-deg",
        "--canny-low",
        "--hough-votes",
        "--label-blur-px",
    ] {
        assert!(text.contains(flag), "{flag} missing from --help");
    }
    let top = run(&["--help"]);
    assert!(String::from_utf8_lossy(&top.stdout).contains("Exit codes"));
}

#[test]
fn worker_count_does_not_change_the_output() {
    let dir = tempfile::tempdir().unwrap();
    let mut outputs = Vec::new();
    for threads in ["1", "3"] {
        let out = dir.path().join(format!("t{threads}"));
        let o = run(&[
            "guide",
            fixture("module_sweep.mp4").to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--png-every",
            "10",
            "--threads",
            threads,
            "-q",
        ]);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        outputs.push(out);
    }
    let a = std::fs::read(outputs[0].join("guidance.jsonl")).unwrap();
    let b = std::fs::read(outputs[1].join("guidance.jsonl")).unwrap();
    assert!(!a.is_empty());
    assert!(a == b, "guidance differs between 1 and 3 workers");
    let frames: Vec<Value> = read_jsonl(&outputs[1].join("guidance.jsonl"));
    let order: Vec<u64> = frames
        .iter()
        .map(|f| f["frame"].as_u64().unwrap())
        .collect();
    assert_eq!(
        order,
        (0..order.len() as u64).collect::<Vec<_>>(),
        "frame order"
    );
    for name in ["frame_000000.png", "frame_000010.png"] {
        let pa = std::fs::read(outputs[0].join("frames").join(name)).unwrap();
        let pb = std::fs::read(outputs[1].join("frames").join(name)).unwrap();
        assert!(pa == pb, "{name} differs between 1 and 3 workers");
    }
}

#[test]
fn bench_prints_decode_and_guide_figures() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("bench.json");
    let o = run(&[
        "bench",
        fixture("module_sweep.mp4").to_str().unwrap(),
        "--frames",
        "6",
        "--baseline",
        "--json",
        json.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let table = String::from_utf8_lossy(&o.stdout);
    for word in [
        "decode only",
        "guide",
        "full-resolution",
        "x decode",
        "labels",
    ] {
        assert!(table.contains(word), "no '{word}' in\n{table}");
    }
    let doc: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let passes = doc["passes"].as_array().unwrap();
    assert_eq!(passes.len(), 4, "decode, guide, baseline, decode again");
    for p in passes {
        assert_eq!(p["frames"], 6, "{p}");
        assert!(p["fps"].as_f64().unwrap() > 0.0);
        assert!(p["cpu_ms_per_frame"].as_f64().unwrap() > 0.0);
    }
    assert_eq!(passes[2]["analysis_height"], 0);
    assert_eq!(passes[2]["threads"], 1);
    assert!(doc["guide_over_decode"].as_f64().unwrap().is_finite());
}

#[test]
fn guide_writes_a_timeline_and_a_self_contained_report() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r");
    let o = run(&[
        "guide",
        fixture("module_sweep.mp4").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--png-every",
        "8",
        "-q",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let plot = image::open(out.join("timeline.png")).unwrap();
    assert!(plot.width() >= 800 && plot.height() >= 400);
    let page = std::fs::read_to_string(out.join("report.html")).unwrap();
    // The plot and the six keyframes (frames 0, 8, ..., 40), inline.
    assert_eq!(
        page.matches("src=\"data:image/png;base64,").count(),
        7,
        "{}",
        &page[..400.min(page.len())]
    );
    assert!(!page.contains("http://") && !page.contains("https://"));
    assert!(page.contains("module_sweep.mp4") && page.contains("rotate_left"));
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["outputs"]["report"], "report.html");
}

#[test]
fn read_text_without_the_model_says_so_once_and_runs_on() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = std::process::Command::new(common::bin())
        .env("TESSDATA_PREFIX", dir.path())
        .args([
            "guide",
            fixture("module_sweep.mp4").to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--png-every",
            "0",
            "--read-text",
            "-q",
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let err = stderr(&o);
    assert_eq!(err.matches("tesseract-ocr-eng").count(), 1, "{err}");
    let frames: Vec<Value> = read_jsonl(&out.join("guidance.jsonl"));
    assert!(frames
        .iter()
        .flat_map(|f| f["labels"].as_array().unwrap())
        .all(|l| l["text"].is_null()));
}

#[test]
fn read_text_lists_the_plates_of_a_video_in_labels_json() {
    if !can_read_plates() {
        eprintln!("skipped: no Tesseract model (tesseract-ocr-eng)");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("plate.png");
    drawn_plate_png(&png);
    let clip = dir.path().join("plate.mp4");
    let made = std::process::Command::new("ffmpeg")
        .args(["-loglevel", "error", "-y", "-loop", "1", "-i"])
        .arg(&png)
        .args(["-t", "1", "-r", "10", "-pix_fmt", "yuv420p"])
        .arg(&clip)
        .status()
        .unwrap();
    assert!(made.success());
    let out = dir.path().join("out");
    let o = run(&[
        "guide",
        clip.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--png-every",
        "0",
        "--read-text",
        "-q",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let listed: Value =
        serde_json::from_slice(&std::fs::read(out.join("labels.json")).unwrap()).unwrap();
    let plates = listed.as_array().unwrap();
    assert_eq!(plates.len(), 1, "{listed}");
    assert_eq!(plates[0]["text"], "HV 07");
    // Shown from the second reading on (frame 3: one in --label-every 3
    // frames reads, and two readings must agree).
    assert_eq!(
        (
            plates[0]["first_frame"].as_u64(),
            plates[0]["frames"].as_u64()
        ),
        (Some(3), Some(7))
    );
    assert!(out.join(plates[0]["crop"].as_str().unwrap()).is_file());
    let plain = dir.path().join("plain");
    let o = run(&[
        "guide",
        clip.to_str().unwrap(),
        "--out",
        plain.to_str().unwrap(),
        "--png-every",
        "0",
        "-q",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(
        !plain.join("labels.json").exists(),
        "an inventory without --read-text"
    );
}

#[test]
fn read_text_reads_the_fixture_plate_and_invents_none() {
    if !can_read_plates() {
        eprintln!("skipped: no Tesseract model (tesseract-ocr-eng)");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = run(&[
        "guide",
        fixture("module_sweep.mp4").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--png-every",
        "0",
        "--read-text",
        "-q",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let listed: Value =
        serde_json::from_slice(&std::fs::read(out.join("labels.json")).unwrap()).unwrap();
    let texts: Vec<&str> = listed
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["text"].as_str().unwrap())
        .collect();
    assert_eq!(texts, ["V-101"], "{listed}");
    // Most frames show it; none shows another text.
    let frames: Vec<Value> = read_jsonl(&out.join("guidance.jsonl"));
    let shown: Vec<&str> = frames
        .iter()
        .flat_map(|f| f["labels"].as_array().unwrap())
        .filter_map(|l| l["text"].as_str())
        .collect();
    assert!(shown.len() >= 24, "{} of 48 frames", shown.len());
    assert!(shown.iter().all(|t| *t == "V-101"), "{shown:?}");
}

#[test]
fn progress_off_a_terminal_is_plain_lines_and_quiet_is_silent() {
    let dir = tempfile::tempdir().unwrap();
    let clip = fixture("module_sweep.mp4");
    let guide = |out: &str, extra: &[&str]| {
        let out = dir.path().join(out);
        let mut args = vec![
            "guide",
            clip.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--png-every",
            "0",
        ];
        args.extend_from_slice(extra);
        run(&args)
    };
    // stderr is a pipe here, never a terminal.
    let o = guide("quiet", &["-q"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_eq!(stderr(&o), "", "nothing at all with -q");
    let o = guide("shown", &[]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        !err.contains('\r') && !err.contains('\x1b'),
        "no bar drawn off a terminal: {err:?}"
    );
    let lines: Vec<&str> = err.lines().collect();
    // Progress lines (one every 10 s: none on a fast machine) say their
    // frames out of the 48 reported; the last line closes the run.
    for l in &lines[..lines.len() - 1] {
        assert!(
            l.starts_with("rovvision: module_sweep.mp4: ") && l.contains("/48 frames"),
            "{l}"
        );
    }
    assert!(
        lines
            .last()
            .unwrap()
            .starts_with("rovvision: 48 frames analysed in"),
        "{err}"
    );
}
