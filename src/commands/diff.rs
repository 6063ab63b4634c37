//! `rovvision diff EXPECTED ACTUAL`: two `guide` output folders, frame by
//! frame, for golden tests in CI.

use crate::cli::DiffArgs;
use anyhow::Result;
use rovvision::error::{exit, input_error, output_error, usage_error};
use rovvision::output::write_atomic;
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Exit code when ACTUAL differs from EXPECTED beyond the tolerances.
pub const REGRESSION: i32 = 1;

fn read_guidance(dir: &Path) -> Result<BTreeMap<u64, Value>> {
    let path = if dir.is_dir() {
        dir.join("guidance.jsonl")
    } else {
        dir.to_path_buf()
    };
    let text = std::fs::read_to_string(&path)
        .map_err(|e| input_error(format!("cannot read {}: {e}", path.display())))?;
    let mut frames = BTreeMap::new();
    for (n, line) in text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
    {
        let v: Value = serde_json::from_str(line).map_err(|e| {
            input_error(format!("{} line {}: not JSON ({e})", path.display(), n + 1))
        })?;
        let frame = v["frame"].as_u64().ok_or_else(|| {
            input_error(format!("{} line {}: no \"frame\"", path.display(), n + 1))
        })?;
        frames.insert(frame, v);
    }
    Ok(frames)
}

fn num(v: &Value, path: &[&str]) -> Option<f64> {
    path.iter().try_fold(v, |v, k| v.get(*k))?.as_f64()
}

fn text<'a>(v: &'a Value, path: &[&str]) -> Option<&'a str> {
    path.iter().try_fold(v, |v, k| v.get(*k))?.as_str()
}

fn iou(a: &[i64], b: &[i64]) -> f64 {
    let ix = ((a[0] + a[2]).min(b[0] + b[2]) - a[0].max(b[0])).max(0);
    let iy = ((a[1] + a[3]).min(b[1] + b[3]) - a[1].max(b[1])).max(0);
    let inter = (ix * iy) as f64;
    let union = (a[2] * a[3] + b[2] * b[3]) as f64 - inter;
    if union > 0.0 {
        inter / union
    } else {
        0.0
    }
}

fn boxes(v: &Value) -> Vec<Vec<i64>> {
    v["labels"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|l| {
                    let b: Vec<i64> = l["bbox"]
                        .as_array()?
                        .iter()
                        .filter_map(|x| x.as_i64())
                        .collect();
                    (b.len() == 4).then_some(b)
                })
                .collect()
        })
        .unwrap_or_default()
}

/// What differs between two guidance lines of the same frame; empty when
/// they agree within the tolerances.
fn compare_frame(e: &Value, a: &Value, args: &DiffArgs) -> Vec<String> {
    let mut out = Vec::new();
    for key in [
        &["suggestion"][..],
        &["rotation", "direction"],
        &["translation", "direction"],
        &["maneuver", "sway"],
    ] {
        let (x, y) = (text(e, key), text(a, key));
        if x != y {
            out.push(format!(
                "{}: {} -> {}",
                key.join("."),
                x.unwrap_or("null"),
                y.unwrap_or("null")
            ));
        }
    }
    let numbers: [(&[&str], f64); 5] = [
        (&["rotation", "psi_deg"], args.angle_tol_deg),
        (&["rotation", "yaw_correction_deg"], args.angle_tol_deg),
        (&["translation", "offset_px"], args.px_tol),
        (&["vanishing_point", "x"], args.vp_tol_px),
        (&["vanishing_point", "y"], args.vp_tol_px),
    ];
    for (key, tol) in numbers {
        match (num(e, key), num(a, key)) {
            (Some(x), Some(y)) if (x - y).abs() > tol => {
                out.push(format!("{}: {x} -> {y} (tolerance {tol})", key.join(".")))
            }
            (Some(_), None) | (None, Some(_)) => {
                out.push(format!("{}: present in only one", key.join(".")))
            }
            _ => {}
        }
    }
    let (be, ba) = (boxes(e), boxes(a));
    if be.len() != ba.len() {
        out.push(format!("labels: {} -> {}", be.len(), ba.len()));
    } else {
        for b in &be {
            if !ba.iter().any(|c| iou(b, c) >= args.label_iou) {
                out.push(format!(
                    "label {b:?}: no box in ACTUAL with IoU >= {}",
                    args.label_iou
                ));
            }
        }
    }
    out
}

/// Root-mean-square difference of two images of the same size (0-255
/// scale, all channels), and a difference image (|a - b| x 4).
fn image_rms(e: &Path, a: &Path) -> Result<(f64, Option<image::RgbImage>)> {
    let load = |p: &Path| {
        image::open(p)
            .map(|i| i.to_rgb8())
            .map_err(|err| input_error(format!("cannot read {}: {err}", p.display())))
    };
    let (ie, ia) = (load(e)?, load(a)?);
    if ie.dimensions() != ia.dimensions() {
        return Ok((f64::INFINITY, None));
    }
    let mut sum = 0.0f64;
    let mut diff = image::RgbImage::new(ie.width(), ie.height());
    for ((pe, pa), pd) in ie.pixels().zip(ia.pixels()).zip(diff.pixels_mut()) {
        for c in 0..3 {
            let d = pe[c] as f64 - pa[c] as f64;
            sum += d * d;
            pd[c] = (d.abs() * 4.0).min(255.0) as u8;
        }
    }
    let n = (ie.width() as f64) * (ie.height() as f64) * 3.0;
    Ok(((sum / n.max(1.0)).sqrt(), Some(diff)))
}

fn pngs(dir: &Path) -> BTreeMap<String, PathBuf> {
    std::fs::read_dir(dir.join("frames"))
        .map(|rd| {
            rd.filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|x| x == "png"))
                .filter_map(|p| Some((p.file_name()?.to_string_lossy().into_owned(), p)))
                .collect()
        })
        .unwrap_or_default()
}

pub fn diff(args: &DiffArgs) -> Result<i32> {
    for (name, v) in [
        ("--angle-tol-deg", args.angle_tol_deg),
        ("--px-tol", args.px_tol),
        ("--vp-tol-px", args.vp_tol_px),
        ("--image-rms", args.image_rms),
    ] {
        if !(v >= 0.0 && v.is_finite()) {
            return Err(usage_error(format!("{name} must be zero or more, got {v}")));
        }
    }
    if !(0.0..=1.0).contains(&args.label_iou) {
        return Err(usage_error(format!(
            "--label-iou must be in [0, 1], got {}",
            args.label_iou
        )));
    }
    let expected = read_guidance(&args.expected)?;
    let actual = read_guidance(&args.actual)?;
    let mut report = Vec::new();
    let mut frames_differing = 0usize;
    for frame in expected
        .keys()
        .chain(actual.keys())
        .collect::<std::collections::BTreeSet<_>>()
    {
        let problems = match (expected.get(frame), actual.get(frame)) {
            (Some(e), Some(a)) => compare_frame(e, a, args),
            (Some(_), None) => vec!["missing in ACTUAL".to_string()],
            (None, Some(_)) => vec!["not in EXPECTED".to_string()],
            (None, None) => unreachable!(),
        };
        if !problems.is_empty() {
            frames_differing += 1;
            report.push(format!("frame {frame}: {}", problems.join("; ")));
        }
    }

    let diff_dir = args
        .diff_dir
        .clone()
        .unwrap_or_else(|| args.actual.join("diff"));
    let (pe, pa) = (pngs(&args.expected), pngs(&args.actual));
    let mut images_differing = 0usize;
    let mut worst = 0.0f64;
    for (name, e) in &pe {
        let Some(a) = pa.get(name) else {
            images_differing += 1;
            report.push(format!("{name}: missing in ACTUAL"));
            continue;
        };
        let (rms, diff_img) = image_rms(e, a)?;
        worst = worst.max(rms);
        if rms > args.image_rms {
            images_differing += 1;
            match diff_img {
                Some(img) => {
                    std::fs::create_dir_all(&diff_dir).map_err(|err| {
                        output_error(format!("cannot create {}: {err}", diff_dir.display()))
                    })?;
                    let path = diff_dir.join(name);
                    let mut bytes = Vec::new();
                    img.write_to(
                        &mut std::io::Cursor::new(&mut bytes),
                        image::ImageFormat::Png,
                    )?;
                    write_atomic(&path, &bytes)?;
                    report.push(format!(
                        "{name}: RMS {rms:.2} > {} (difference image {})",
                        args.image_rms,
                        path.display()
                    ));
                }
                None => report.push(format!("{name}: image sizes differ")),
            }
        }
    }
    for name in pa.keys().filter(|n| !pe.contains_key(*n)) {
        images_differing += 1;
        report.push(format!("{name}: not in EXPECTED"));
    }

    let regression = frames_differing > 0 || images_differing > 0;
    let mut out = format!(
        "rovvision diff: {} frames compared, {frames_differing} differ; {} images compared, {images_differing} differ (largest RMS {:.2})\n",
        expected.len().max(actual.len()),
        pe.len(),
        if worst.is_finite() { worst } else { f64::NAN }
    );
    let shown = report.len().min(args.max_lines);
    for line in &report[..shown] {
        out += &format!("  {line}\n");
    }
    if report.len() > shown {
        out += &format!("  ... and {} more\n", report.len() - shown);
    }
    out += if regression {
        "REGRESSION\n"
    } else {
        "no differences beyond the tolerances\n"
    };
    print!("{out}");
    Ok(if regression { REGRESSION } else { exit::OK })
}
