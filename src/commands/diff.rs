//! `rovvision diff EXPECTED ACTUAL`: two `guide` output folders, frame by
//! frame, for golden tests in CI.

use crate::cli::DiffArgs;
use anyhow::Result;
use rovvision::error::{exit, input_error, output_error, usage_error};
use rovvision::output::write_atomic;
use rovvision::report::GuidanceLine;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Exit code when ACTUAL differs from EXPECTED beyond the tolerances.
pub const REGRESSION: i32 = 1;

/// Why a line is not a guidance line, in the words of the untyped reading
/// (not JSON, no `frame`), else the typed reading's reason.
fn unreadable(path: &Path, n: usize, line: &str, typed: serde_json::Error) -> anyhow::Error {
    let at = format!("{} line {}", path.display(), n + 1);
    match serde_json::from_str::<serde_json::Value>(line) {
        Err(e) => input_error(format!("{at}: not JSON ({e})")),
        Ok(v) if v["frame"].as_u64().is_none() => input_error(format!("{at}: no \"frame\"")),
        Ok(_) => input_error(format!("{at}: not a guidance line ({typed})")),
    }
}

fn read_guidance(dir: &Path) -> Result<BTreeMap<u64, GuidanceLine>> {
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
        let g: GuidanceLine =
            serde_json::from_str(line).map_err(|e| unreadable(&path, n, line, e))?;
        frames.insert(g.frame, g);
    }
    Ok(frames)
}

/// The JSON name of a unit variant (`rotate_left`, `hold`).
fn name<T: Serialize>(v: &T) -> String {
    match serde_json::to_value(v) {
        Ok(serde_json::Value::String(s)) => s,
        _ => "?".to_string(),
    }
}

fn iou(a: &[i64; 4], b: &[i64; 4]) -> f64 {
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

fn boxes(g: &GuidanceLine) -> Vec<[i64; 4]> {
    g.labels.iter().map(|l| l.bbox.map(i64::from)).collect()
}

/// The compared words of a line: suggestion and directions.
fn words(g: &GuidanceLine) -> [(&'static str, Option<String>); 4] {
    [
        ("suggestion", Some(name(&g.suggestion))),
        (
            "rotation.direction",
            g.rotation.as_ref().map(|r| name(&r.direction)),
        ),
        (
            "translation.direction",
            g.translation.as_ref().map(|t| name(&t.direction)),
        ),
        ("maneuver.sway", g.maneuver.as_ref().map(|m| name(&m.sway))),
    ]
}

/// The compared numbers of a line, with their tolerances.
fn numbers(g: &GuidanceLine, args: &DiffArgs) -> [(&'static str, Option<f64>, f64); 5] {
    let (r, t, vp) = (&g.rotation, &g.translation, &g.vanishing_point);
    [
        (
            "rotation.psi_deg",
            r.as_ref().map(|r| r.psi_deg),
            args.angle_tol_deg,
        ),
        (
            "rotation.yaw_correction_deg",
            r.as_ref().map(|r| r.yaw_correction_deg),
            args.angle_tol_deg,
        ),
        (
            "translation.offset_px",
            t.as_ref().map(|t| t.offset_px),
            args.px_tol,
        ),
        (
            "vanishing_point.x",
            vp.as_ref().map(|p| p.x),
            args.vp_tol_px,
        ),
        (
            "vanishing_point.y",
            vp.as_ref().map(|p| p.y),
            args.vp_tol_px,
        ),
    ]
}

/// What differs between two guidance lines of the same frame; empty when
/// they agree within the tolerances.
fn compare_frame(e: &GuidanceLine, a: &GuidanceLine, args: &DiffArgs) -> Vec<String> {
    let mut out = Vec::new();
    for ((key, x), (_, y)) in words(e).into_iter().zip(words(a)) {
        if x != y {
            out.push(format!(
                "{key}: {} -> {}",
                x.as_deref().unwrap_or("null"),
                y.as_deref().unwrap_or("null")
            ));
        }
    }
    for ((key, x, tol), (_, y, _)) in numbers(e, args).into_iter().zip(numbers(a, args)) {
        match (x, y) {
            (Some(x), Some(y)) if (x - y).abs() > tol => {
                out.push(format!("{key}: {x} -> {y} (tolerance {tol})"))
            }
            (Some(_), None) | (None, Some(_)) => out.push(format!("{key}: present in only one")),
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

fn check_tolerances(args: &DiffArgs) -> Result<()> {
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
    Ok(())
}

/// Compares the frames of both (all frames in either, by number); returns
/// how many differ and adds a line for each to `report`.
fn compare_guidance(
    expected: &BTreeMap<u64, GuidanceLine>,
    actual: &BTreeMap<u64, GuidanceLine>,
    args: &DiffArgs,
    report: &mut Vec<String>,
) -> usize {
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
    frames_differing
}

/// Image comparison: how many of the annotated frames differ, and the
/// largest RMS of those of the same size.
struct ImageDiff {
    compared: usize,
    differing: usize,
    worst: f64,
}

/// Compares the annotated frames of both; writes a difference image for
/// each beyond `--image-rms` into the diff folder and adds a line for
/// each difference to `report`.
fn compare_images(args: &DiffArgs, report: &mut Vec<String>) -> Result<ImageDiff> {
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
                    let path = write_difference(&diff_dir, name, &img)?;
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
    Ok(ImageDiff {
        compared: pe.len(),
        differing: images_differing,
        worst,
    })
}

/// Writes a difference image as `diff_dir/name`; returns its path.
fn write_difference(diff_dir: &Path, name: &str, img: &image::RgbImage) -> Result<PathBuf> {
    std::fs::create_dir_all(diff_dir)
        .map_err(|err| output_error(format!("cannot create {}: {err}", diff_dir.display())))?;
    let path = diff_dir.join(name);
    let mut bytes = Vec::new();
    img.write_to(
        &mut std::io::Cursor::new(&mut bytes),
        image::ImageFormat::Png,
    )?;
    write_atomic(&path, &bytes)?;
    Ok(path)
}

pub fn diff(args: &DiffArgs) -> Result<i32> {
    check_tolerances(args)?;
    let expected = read_guidance(&args.expected)?;
    let actual = read_guidance(&args.actual)?;
    let mut report = Vec::new();
    let frames_differing = compare_guidance(&expected, &actual, args, &mut report);
    let images = compare_images(args, &mut report)?;

    let regression = frames_differing > 0 || images.differing > 0;
    let mut out = format!(
        "rovvision diff: {} frames compared, {frames_differing} differ; {} images compared, {} differ (largest RMS {:.2})\n",
        expected.len().max(actual.len()),
        images.compared,
        images.differing,
        if images.worst.is_finite() { images.worst } else { f64::NAN }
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

#[cfg(test)]
mod tests {
    use super::*;
    use rovvision::stages::rotation::Direction;
    use rovvision::stages::suggestion::Suggestion;

    fn message(text: &str) -> String {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("guidance.jsonl");
        std::fs::write(&path, text).unwrap();
        let err = read_guidance(dir.path()).err().unwrap();
        let shown = format!("{err:#}");
        assert_eq!(
            rovvision::error::exit_code_of(&err),
            rovvision::error::exit::INPUT
        );
        assert!(!shown.contains('\n'), "one line: {shown}");
        shown.replace(&path.display().to_string(), "FILE")
    }

    #[test]
    fn unreadable_lines_are_named_by_file_and_line() {
        let ok = "{\"frame\": 0, \"extra\": [1]}\n\n";
        assert!(message(&format!("{ok}not json\n")).starts_with("FILE line 3: not JSON ("));
        assert_eq!(
            message(&format!("{ok}{{\"pts_ms\": 1}}\n")),
            "FILE line 3: no \"frame\""
        );
        assert_eq!(
            message(&format!("{ok}{{\"frame\": -1}}\n")),
            "FILE line 3: no \"frame\""
        );
        let m = message(&format!("{ok}{{\"frame\": 2, \"suggestion\": \"dive\"}}\n"));
        assert!(
            m.starts_with("FILE line 3: not a guidance line (unknown variant `dive`"),
            "{m}"
        );
    }

    #[test]
    fn variants_are_named_as_in_the_json() {
        assert_eq!(name(&Suggestion::RotateLeft), "rotate_left");
        assert_eq!(name(&Direction::Hold), "hold");
    }
}
