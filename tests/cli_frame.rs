//! `rovvision frame` end to end: the worked example of docs/format.md and its mirror; bad and odd inputs are in tests/bad_input.rs.

mod common;

use common::*;
use opencv::core::Mat;

/// f = 800 px at 1280 wide.
fn hfov_800() -> String {
    format!("{}", 2.0 * (640.0f64 / 800.0).atan().to_degrees())
}

fn frame_json(img: &Mat, extra: &[&str]) -> serde_json::Value {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("in.png");
    write_image(&path, img);
    let mut args = vec!["frame", path.to_str().unwrap()];
    args.extend_from_slice(extra);
    let out = run(&args);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let v = json(&out);
    assert_guidance_shape(&v);
    v
}

#[test]
fn spec_worked_example_gives_plus_ten_degrees() {
    let hfov = hfov_800();
    let img = face_below_edge(1280, 720, (101, 132), (869, 69));
    let v = frame_json(&img, &["--hfov-deg", &hfov, "--tilt-deg", "45"]);
    let psi = v["rotation"]["psi_deg"].as_f64().unwrap();
    eprintln!("worked example: psi = {psi}");
    assert!((psi - 10.0).abs() <= 0.5, "psi {psi}");
    assert_eq!(v["rotation"]["direction"], "left");
    assert_eq!(v["suggestion"], "rotate_left");
    assert!(v["rotation"]["image_angle_deg"].as_f64().unwrap() > 0.0);
    assert_eq!(v["maneuver"]["sway"], "right");
    // The lateral target is the edge's midpoint, (485, 100.5): left of centre.
    let off = v["translation"]["offset_px"].as_f64().unwrap();
    assert!((off - (485.0 - 640.0)).abs() < 15.0, "offset {off}");
    assert_eq!(v["translation"]["direction"], "left");
}

#[test]
fn spec_worked_example_mirror_gives_minus_ten_degrees() {
    let hfov = hfov_800();
    let img = face_below_edge(1280, 720, (411, 69), (1179, 132));
    let v = frame_json(&img, &["--hfov-deg", &hfov]);
    let psi = v["rotation"]["psi_deg"].as_f64().unwrap();
    eprintln!("worked example, mirrored: psi = {psi}");
    assert!((psi + 10.0).abs() <= 0.5, "psi {psi}");
    assert_eq!(v["suggestion"], "rotate_right");
    assert_eq!(v["maneuver"]["sway"], "left");
}

#[test]
fn camera_height_adds_metric_offset() {
    let img = face_below_edge(1280, 720, (200, 400), (900, 400));
    let v = frame_json(&img, &["--camera-height-m", "1.5"]);
    let off_m = v["translation"]["offset_m"].as_f64().unwrap();
    // Midpoint x = 550, 90 px left of centre, below the image centre row.
    assert!(off_m < 0.0 && off_m > -1.0, "{off_m}");
    assert!(v["rotation"]["psi_deg"].as_f64().unwrap().abs() < 0.5);
    let without = frame_json(&img, &[]);
    assert!(without["translation"].get("offset_m").is_none());
}

#[test]
fn level_centred_edge_holds() {
    let img = face_below_edge(1280, 720, (240, 420), (1040, 420));
    let v = frame_json(&img, &[]);
    assert_eq!(v["suggestion"], "hold", "{v}");
    assert_eq!(v["rotation"]["direction"], "hold");
    assert_eq!(v["maneuver"]["sway"], "hold");
}

#[test]
fn annotated_png_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("in.png");
    let png = dir.path().join("out.png");
    write_image(&input, &face_below_edge(640, 360, (50, 200), (600, 180)));
    let out = run(&[
        "frame",
        input.to_str().unwrap(),
        "--png",
        png.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let img = image::open(&png).unwrap();
    assert_eq!((img.width(), img.height()), (640, 360));
}

#[test]
fn closed_stdout_pipe_is_not_a_crash() {
    use std::process::{Command, Stdio};
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("in.png");
    write_image(&input, &face_below_edge(320, 240, (20, 120), (300, 110)));
    let mut child = Command::new(bin())
        .args(["frame", input.to_str().unwrap(), "--pretty"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    assert!(!stderr(&out).contains("panicked"), "{}", stderr(&out));
    assert_eq!(out.status.code(), Some(0));
}

#[test]
fn frame_with_read_text_prints_a_clean_plates_text() {
    if !can_read_plates() {
        eprintln!("skipped: no Tesseract model (tesseract-ocr-eng)");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("plate.png");
    drawn_plate_png(&png);
    let o = run(&["frame", png.to_str().unwrap(), "--read-text"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["labels"][0]["text"], "HV 07", "{v}");
    let off = run(&["frame", png.to_str().unwrap()]);
    let v: serde_json::Value = serde_json::from_slice(&off.stdout).unwrap();
    assert!(
        v["labels"][0]["text"].is_null(),
        "read without --read-text: {v}"
    );
}
