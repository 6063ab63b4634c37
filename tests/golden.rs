//! Golden tests: the annotated PNG and the guidance JSON of fixture frames
//! against committed expectations (through `rovvision diff` and a finer
//! field-by-field comparison), within a tolerance that allows for
//! decoder and floating-point differences but not for a moved line.
//!
//! After an intended change, look at the new PNGs, then bless them:
//!     ROVVISION_BLESS=1 cargo test --test golden

mod common;

use common::*;
use serde_json::Value;
use std::path::Path;

fn tolerance(key: &str) -> f64 {
    match key {
        "psi_deg" | "yaw_correction_deg" | "image_angle_deg" | "turn_deg" => 0.3,
        "theta" => 0.01,
        "rho" => 3.0,
        "offset_px" | "x" | "y" | "segment" => 8.0,
        "bbox" => 6.0,
        "hough" => f64::INFINITY, // the raw Hough count is not a contract
        // [rho, theta, class]: a level line may sit either side of theta = pi/2
        // (class 1 or 2); rho and theta are held by the rotation fields.
        "items" => 1.5,
        "pts_ms" => 0.5,
        _ => 1e-9,
    }
}

fn compare(key: &str, got: &Value, want: &Value, path: &str, errors: &mut Vec<String>) {
    match (got, want) {
        (Value::Number(g), Value::Number(w)) => {
            let (g, w) = (g.as_f64().unwrap(), w.as_f64().unwrap());
            // Vanishing points far outside the frame move more per pixel of line.
            let tol = if key == "x" || key == "y" {
                tolerance(key).max(0.02 * w.abs())
            } else {
                tolerance(key)
            };
            if (g - w).abs() > tol {
                errors.push(format!("{path}: {g} vs {w} (tolerance {tol})"));
            }
        }
        (Value::Array(g), Value::Array(w)) => {
            if g.len() != w.len() {
                errors.push(format!("{path}: {} items vs {}", g.len(), w.len()));
                return;
            }
            for (i, (a, b)) in g.iter().zip(w).enumerate() {
                compare(key, a, b, &format!("{path}[{i}]"), errors);
            }
        }
        (Value::Object(g), Value::Object(w)) => {
            for (k, wv) in w {
                match g.get(k) {
                    Some(gv) => compare(k, gv, wv, &format!("{path}.{k}"), errors),
                    None => errors.push(format!("{path}.{k} missing")),
                }
            }
            for k in g.keys().filter(|k| !w.contains_key(*k)) {
                errors.push(format!("{path}.{k} is new"));
            }
        }
        (g, w) if g == w => {}
        (g, w) => errors.push(format!("{path}: {g} vs {w}")),
    }
}

fn compare_png(got: &Path, want: &Path) -> Result<(), String> {
    let g = image::open(got).unwrap().to_rgb8();
    let w = image::open(want).unwrap().to_rgb8();
    if g.dimensions() != w.dimensions() {
        return Err(format!("size {:?} vs {:?}", g.dimensions(), w.dimensions()));
    }
    let (mut sum, mut far) = (0u64, 0u64);
    for (a, b) in g.pixels().zip(w.pixels()) {
        let d = (0..3)
            .map(|c| (a[c] as i32 - b[c] as i32).unsigned_abs())
            .max()
            .unwrap();
        sum += d as u64;
        if d > 48 {
            far += 1;
        }
    }
    let n = (g.width() * g.height()) as f64;
    let (mean, far_frac) = (sum as f64 / n, far as f64 / n);
    if mean > 1.5 || far_frac > 0.005 {
        return Err(format!(
            "mean difference {mean:.3}, {:.3}% of pixels far off",
            100.0 * far_frac
        ));
    }
    Ok(())
}

fn golden_frame(frame: u64, start: &str, end: &str) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("g");
    let o = run(&[
        "guide",
        fixture("module_sweep.mp4").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--start",
        start,
        "--end",
        end,
        "--png-every",
        "1",
        "-q",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let text = std::fs::read_to_string(out.join("guidance.jsonl")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 1, "exactly frame {frame} selected");
    let got: Value = serde_json::from_str(lines[0]).unwrap();
    assert_eq!(got["frame"], frame);
    let png = out.join("frames").join(format!("frame_{frame:06}.png"));
    // The golden data is a `guide` output folder of one frame, so the
    // same `rovvision diff` a team would run in CI checks it.
    let golden_dir = fixture("golden").join(format!("frame_{frame:06}"));
    let want_jsonl = golden_dir.join("guidance.jsonl");
    let want_png = golden_dir
        .join("frames")
        .join(format!("frame_{frame:06}.png"));
    if std::env::var_os("ROVVISION_BLESS").is_some() {
        std::fs::create_dir_all(want_png.parent().unwrap()).unwrap();
        std::fs::write(&want_jsonl, lines[0].to_string() + "\n").unwrap();
        std::fs::copy(&png, &want_png).unwrap();
        return;
    }
    let d = run(&["diff", golden_dir.to_str().unwrap(), out.to_str().unwrap()]);
    assert_eq!(
        d.status.code(),
        Some(0),
        "rovvision diff against {}:\n{}{}",
        golden_dir.display(),
        String::from_utf8_lossy(&d.stdout),
        stderr(&d)
    );
    let want: Value = serde_json::from_str(&std::fs::read_to_string(&want_jsonl).unwrap()).unwrap();
    let mut errors = Vec::new();
    compare("", &got, &want, "", &mut errors);
    assert!(
        errors.is_empty(),
        "frame {frame} JSON differs from {}:\n{}",
        want_jsonl.display(),
        errors.join("\n")
    );
    if let Err(e) = compare_png(&png, &want_png) {
        let keep = std::env::temp_dir().join(format!("rovvision-golden-frame_{frame:06}.png"));
        let _ = std::fs::copy(&png, &keep);
        panic!(
            "frame {frame} PNG differs from {}: {e} (new image kept at {})",
            want_png.display(),
            keep.display()
        );
    }
}

#[test]
fn golden_rotation_frame() {
    // Frame 8 (0.667 s): turned 1.9 degrees clockwise.
    golden_frame(8, "0.6", "0.7");
}

#[test]
fn golden_sway_frame() {
    // Frame 30 (2.5 s): square on, module 0.2 m to starboard.
    golden_frame(30, "2.45", "2.55");
}

#[test]
fn comparator_catches_a_moved_line() {
    let want: Value = serde_json::json!({"rotation": {"psi_deg": 2.0, "direction": "left"}, "labels": [{"bbox": [1, 2, 3, 4]}]});
    let mut errors = Vec::new();
    compare(
        "",
        &serde_json::json!({"rotation": {"psi_deg": 2.1, "direction": "left"}, "labels": [{"bbox": [2, 2, 3, 4]}]}),
        &want,
        "",
        &mut errors,
    );
    assert!(errors.is_empty(), "{errors:?}");
    compare(
        "",
        &serde_json::json!({"rotation": {"psi_deg": 3.0, "direction": "right"}, "labels": []}),
        &want,
        "",
        &mut errors,
    );
    assert_eq!(errors.len(), 3, "{errors:?}");
}
