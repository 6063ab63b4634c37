//! `rovvision diff`: a rerun passes, a changed parameter is caught (in the
//! guidance and in the annotated images, with a difference image), bad
//! folders fail with code 3.

mod common;

use common::*;
use std::path::Path;

fn guide(out: &Path, extra: &[&str]) {
    let mut args = vec![
        "guide",
        fixture("module_sweep.mp4")
            .to_str()
            .unwrap()
            .to_string()
            .leak() as &str,
        "--out",
        out.to_str().unwrap(),
        "--start",
        "0.6",
        "--end",
        "1.0",
        "--png-every",
        "1",
        "-q",
    ];
    args.extend_from_slice(extra);
    let o = run(&args);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
}

#[test]
fn rerun_passes_and_changed_parameter_is_caught() {
    let dir = tempfile::tempdir().unwrap();
    let (golden, rerun, changed) = (
        dir.path().join("golden"),
        dir.path().join("rerun"),
        dir.path().join("changed"),
    );
    guide(&golden, &[]);
    guide(&rerun, &["--threads", "1"]);
    let o = run(&["diff", golden.to_str().unwrap(), rerun.to_str().unwrap()]);
    let report = String::from_utf8_lossy(&o.stdout).into_owned();
    assert_eq!(o.status.code(), Some(0), "{report}{}", stderr(&o));
    assert!(report.contains("0 differ"), "{report}");
    assert!(
        !rerun.join("diff").exists(),
        "no difference images for a pass"
    );

    // A wider hold band turns frame 8's small turn into "hold".
    guide(&changed, &["--yaw-tolerance-deg", "3"]);
    let o = run(&["diff", golden.to_str().unwrap(), changed.to_str().unwrap()]);
    let report = String::from_utf8_lossy(&o.stdout).into_owned();
    assert_eq!(o.status.code(), Some(1), "{report}");
    assert!(
        report.contains("frame 8: suggestion: rotate_left -> hold"),
        "{report}"
    );
    assert!(report.contains("REGRESSION"), "{report}");
    let diff_png = changed.join("diff").join("frame_000008.png");
    assert!(diff_png.exists(), "difference image written:\n{report}");
    assert!(report.contains("frame_000008.png: RMS"), "{report}");
    let img = image::open(&diff_png).unwrap().to_rgb8();
    assert!(
        img.pixels().any(|p| p[0] > 0 || p[1] > 0 || p[2] > 0),
        "difference visible"
    );

    // Tolerances are options: a psi tolerance that swallows nothing new
    // still leaves the suggestion change.
    let o = run(&[
        "diff",
        golden.to_str().unwrap(),
        changed.to_str().unwrap(),
        "--angle-tol-deg",
        "10",
        "--image-rms",
        "255",
    ]);
    assert_eq!(o.status.code(), Some(1));
}

#[test]
fn missing_or_broken_folders_fail_with_code_3() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nope");
    let o = run(&["diff", missing.to_str().unwrap(), missing.to_str().unwrap()]);
    assert_fails(&o, 3, "cannot read");
    let broken = dir.path().join("broken");
    std::fs::create_dir_all(&broken).unwrap();
    std::fs::write(broken.join("guidance.jsonl"), "{\"frame\": 0}\nnot json\n").unwrap();
    let o = run(&["diff", broken.to_str().unwrap(), broken.to_str().unwrap()]);
    assert_fails(&o, 3, "line 2");
    let o = run(&[
        "diff",
        broken.to_str().unwrap(),
        broken.to_str().unwrap(),
        "--label-iou",
        "2",
    ]);
    assert_fails(&o, 2, "--label-iou");
}
