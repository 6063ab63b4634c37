//! Accuracy gate: a small freshly rendered set (seed 2024, never used for
//! tuning) through `synth` and `eval --set`, end to end through H.264.
//! The gates sit a little below what the pipeline measured when they were
//! set (README, "Accuracy"); a change that drops below them is a regression.

mod common;

use common::*;
use serde_json::Value;

#[test]
fn generated_set_meets_the_regression_gates() {
    let dir = tempfile::tempdir().unwrap();
    let set = dir.path().join("set");
    let s = set.to_str().unwrap();
    // The six scenarios the gates were set on, and the two blind ones of
    // issue 19 (a lit seabed, a close view over the top plate), whose
    // frames count in the false-structure gate.
    let scenarios = [
        "rotation_sweep",
        "lateral_sweep",
        "corner_orbit",
        "random_walk",
        "label_closeup",
        "open_water",
        "seabed",
        "top_closeup",
    ];
    let mut args = vec![
        "synth", "--out", s, "--frames", "12", "--seed", "2024", "--width", "640", "--height",
        "360", "-q",
    ];
    for scenario in scenarios {
        args.extend(["--scenario", scenario]);
    }
    let o = run(&args);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    for scenario in scenarios {
        assert!(
            set.join(format!("{scenario}.mp4")).exists(),
            "{scenario}.mp4"
        );
        let gt = std::fs::read_to_string(set.join(format!("{scenario}.gt.jsonl"))).unwrap();
        assert_eq!(gt.lines().count(), 12);
    }
    let json = dir.path().join("eval.json");
    let o = run(&["eval", "--set", s, "--json", json.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let table = String::from_utf8_lossy(&o.stdout).into_owned();
    eprintln!("{table}");
    let report: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let all = &report["overall"];
    let get = |k: &str| {
        all[k]
            .as_f64()
            .unwrap_or_else(|| panic!("{k} missing: {all}"))
    };
    assert_eq!(all["frames_truth"], 96);
    assert!(
        get("turn_accuracy") >= 0.9,
        "turn accuracy {}\n{table}",
        get("turn_accuracy")
    );
    assert!(
        get("turn_coverage") >= 0.9,
        "turn coverage {}\n{table}",
        get("turn_coverage")
    );
    assert!(
        // Measured 0.30 deg when set.
        get("yaw_mae_deg") <= 1.0,
        "yaw MAE {}\n{table}",
        get("yaw_mae_deg")
    );
    assert!(
        get("hold_accuracy") >= 0.85,
        "hold accuracy {}\n{table}",
        get("hold_accuracy")
    );
    assert!(
        get("sway_accuracy") >= 0.85,
        "sway accuracy {}\n{table}",
        get("sway_accuracy")
    );
    assert!(
        // Measured 0.83 (P 0.98, R 0.72) when set; 0.12 before the plate
        // boxes of departures 22-23; 0.835 (P 0.98, R 0.73) once the truth
        // moved labels too dim to see to faint_labels.
        get("label_f1") >= 0.7,
        "label F1 {}\n{table}",
        get("label_f1")
    );
    assert!(
        // Over open water, the seabed and the close view over the top
        // plate: 30.6% at the start of issue 19 (the seabed's 11 of 12
        // frames, the top plate's 0), 0% with departure 51.
        get("false_structure_rate") <= 0.05,
        "false structure {}\n{table}",
        get("false_structure_rate")
    );
}

#[test]
fn synth_is_deterministic_and_rejects_bad_options() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    for d in [&a, &b] {
        let o = run(&[
            "synth",
            "--out",
            d.to_str().unwrap(),
            "--scenario",
            "rotation_sweep",
            "--frames",
            "2",
            "--width",
            "320",
            "--height",
            "180",
            "--stills",
            "-q",
        ]);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    }
    let read = |d: &std::path::Path| {
        std::fs::read(d.join("rotation_sweep").join("frame_000001.png")).unwrap()
    };
    assert_eq!(read(&a), read(&b), "same seed, same pixels");
    assert_eq!(
        std::fs::read_to_string(a.join("rotation_sweep.gt.jsonl")).unwrap(),
        std::fs::read_to_string(b.join("rotation_sweep.gt.jsonl")).unwrap()
    );
    assert_fails(
        &run(&["synth", "--out", a.to_str().unwrap(), "--scenario", "nope"]),
        2,
        "unknown scenario",
    );
    assert_fails(
        &run(&["synth", "--out", a.to_str().unwrap(), "--width", "31"]),
        2,
        "--width",
    );
    assert_fails(&run(&["eval", "--truth", "x.gt.jsonl"]), 2, "pairs");
}

#[test]
fn sim_runs_closed_loop_and_reports() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("sim.json");
    let o = run(&[
        "sim",
        "--runs",
        "2",
        "--steps",
        "6",
        "--width",
        "480",
        "--height",
        "270",
        "--json",
        json.to_str().unwrap(),
        "-q",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("closed loop:"));
    let r: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(r["runs"], 2);
    for run in r["results"].as_array().unwrap() {
        let steps = run["steps"].as_u64().unwrap();
        assert!(steps <= 6);
        assert!(run["start_psi_deg"].as_f64().unwrap().abs() <= 35.0);
        assert!(run["start_lateral_m"].as_f64().unwrap().abs() <= 1.5);
        // One suggestion per step, plus the final "hold" when the run stopped on one.
        let sugg = run["suggestions"].as_array().unwrap();
        let n = sugg.len() as u64;
        assert!(
            n == steps || (n == steps + 1 && sugg.last().unwrap() == "hold"),
            "{run}"
        );
    }
}

#[test]
fn legible_plate_in_dark_snowy_water_is_found_through_the_codec() {
    // Set 7373's corner orbit (1280x720, H.264): a legible dim green plate
    // in dark, snowy water, where the Weber contrast of noise reached the
    // ink level over much of the frame and the text's blob merged with it:
    // label recall 13.3% before the ink level followed the noise, 80% after.
    let dir = tempfile::tempdir().unwrap();
    let set = dir.path().join("set");
    let s = set.to_str().unwrap();
    let o = run(&[
        "synth",
        "--out",
        s,
        "--scenario",
        "corner_orbit",
        "--frames",
        "30",
        "--seed",
        "7373",
        "-q",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let json = dir.path().join("eval.json");
    let o = run(&["eval", "--set", s, "--json", json.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let report: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let recall = report["overall"]["label_recall"].as_f64().unwrap();
    assert!(
        recall >= 0.6,
        "label recall {recall}\n{}",
        String::from_utf8_lossy(&o.stdout)
    );
}

#[test]
fn grainy_open_water_gives_no_guidance_and_grain_makes_no_labels() {
    // Rendered open water with uniform grain of +-24 levels on every
    // pixel (a dim, grainy camera): before Canny's thresholds followed the
    // grain (departure 40), edge chains traced from every snow particle
    // made "lines" and two of these six frames got guidance. Nor may the
    // grain make labels.
    use opencv::core::Vec3b;
    use opencv::imgcodecs;
    use opencv::prelude::*;
    let dir = tempfile::tempdir().unwrap();
    let set = render(dir.path(), "open_water", 6, 4242, &["--stills"]);
    let mut state = 4242u64;
    let mut guided = Vec::new();
    let mut labelled = 0;
    for i in 0..6 {
        let png = set.join("open_water").join(format!("frame_{i:06}.png"));
        let mut img = imgcodecs::imread_def(png.to_str().unwrap()).unwrap();
        assert!(!img.empty(), "{}", png.display());
        for y in 0..img.rows() {
            for px in img.at_row_mut::<Vec3b>(y).unwrap() {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let g = ((state >> 33) % 49) as i32 - 24;
                for c in px.iter_mut() {
                    *c = (*c as i32 + g).clamp(0, 255) as u8;
                }
            }
        }
        let grainy = dir.path().join(format!("grainy_{i}.png"));
        write_image(&grainy, &img);
        let o = run(&["frame", grainy.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        let v = json(&o);
        if v["suggestion"] != "search" {
            guided.push((i, v["suggestion"].clone()));
        }
        labelled += v["labels"].as_array().map_or(0, |l| l.len());
    }
    assert!(guided.is_empty(), "guidance in open water: {guided:?}");
    assert_eq!(labelled, 0, "labels made of grain");
}

#[test]
fn hazy_water_through_the_codec_still_shows_the_beams() {
    // Set 6464's random walk with the contrast flattened and lifted (the
    // look of hazy water: beams 8-12 grey levels above it) and encoded
    // again: with the grey stretch capped at 4x the beams' edges fell
    // below Canny's threshold in a quarter of the frames (turn accuracy
    // 76.7% through MPEG-4 part 2 before departure 43, 100% with it).
    use opencv::core::{Mat, Size};
    use opencv::prelude::*;
    use opencv::videoio::{self, VideoCapture, VideoWriter};
    let dir = tempfile::tempdir().unwrap();
    let set = render(dir.path(), "random_walk", 30, 6464, &[]);
    let hazy = dir.path().join("hazy");
    std::fs::create_dir(&hazy).unwrap();
    std::fs::copy(
        set.join("random_walk.gt.jsonl"),
        hazy.join("random_walk.gt.jsonl"),
    )
    .unwrap();
    // Contrast 0.6 about mid-grey, lifted by 15 levels, gamma 1.3.
    let lut: Vec<u8> = (0..256)
        .map(|v| {
            let flat = (0.6 * (v as f64 / 255.0 - 0.5) + 0.5 + 0.06).clamp(0.0, 1.0);
            (255.0 * flat.powf(1.0 / 1.3)).round() as u8
        })
        .collect();
    let mut cap = VideoCapture::from_file(
        set.join("random_walk.mp4").to_str().unwrap(),
        videoio::CAP_FFMPEG,
    )
    .unwrap();
    let mut writer = VideoWriter::new_with_backend(
        hazy.join("random_walk.mp4").to_str().unwrap(),
        videoio::CAP_FFMPEG,
        VideoWriter::fourcc('m', 'p', '4', 'v').unwrap(),
        12.0,
        Size::new(1280, 720),
        true,
    )
    .unwrap();
    assert!(writer.is_opened().unwrap());
    let mut frame = Mat::default();
    let mut frames = 0;
    while cap.read(&mut frame).unwrap() && !frame.empty() {
        let bytes = frame.data_bytes_mut().unwrap();
        for b in bytes.iter_mut() {
            *b = lut[*b as usize];
        }
        writer.write(&frame).unwrap();
        frames += 1;
    }
    writer.release().unwrap();
    assert_eq!(frames, 30);
    let json = dir.path().join("eval.json");
    let o = run(&[
        "eval",
        "--set",
        hazy.to_str().unwrap(),
        "--json",
        json.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let report: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let turn = report["overall"]["turn_accuracy"].as_f64().unwrap();
    assert!(
        turn >= 0.85,
        "turn accuracy {turn}\n{}",
        String::from_utf8_lossy(&o.stdout)
    );
}

/// `synth` of one scenario into `dir/set` (1280x720), checked; the set's
/// folder.
fn render(
    dir: &std::path::Path,
    scenario: &str,
    frames: u32,
    seed: u64,
    extra: &[&str],
) -> std::path::PathBuf {
    let set = dir.join("set");
    let (frames, seed) = (frames.to_string(), seed.to_string());
    let mut args = vec![
        "synth",
        "--out",
        set.to_str().unwrap(),
        "--scenario",
        scenario,
        "--frames",
        &frames,
        "--seed",
        &seed,
        "-q",
    ];
    args.extend_from_slice(extra);
    let o = run(&args);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    set
}

#[test]
fn eval_takes_each_clips_camera_from_its_truth() {
    let dir = tempfile::tempdir().unwrap();
    let set = render(
        dir.path(),
        "rotation_sweep",
        6,
        31,
        &[
            "--width",
            "640",
            "--height",
            "360",
            "--hfov-deg",
            "80",
            "--tilt-deg",
            "35",
        ],
    );
    let s = set.to_str().unwrap();
    let score = |extra: &[&str]| -> Value {
        let json = dir.path().join("eval.json");
        let mut args = vec!["eval", "--set", s, "--json", json.to_str().unwrap()];
        args.extend_from_slice(extra);
        let o = run(&args);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap()
    };
    let from_truth = score(&[]);
    assert_eq!(from_truth, score(&["--hfov-deg", "80", "--tilt-deg", "35"]));
    // Options that name another camera win over the truth's.
    let other = score(&["--hfov-deg", "60", "--tilt-deg", "45"]);
    assert_ne!(other["overall"], from_truth["overall"]);
}
