//! Helpers shared by the integration tests.
#![allow(dead_code)]

use opencv::core::{self, Mat, Point, Scalar, Vector};
use opencv::imgcodecs;
use opencv::imgproc;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_rovvision")
}

pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

pub fn fixture(name: &str) -> PathBuf {
    repo().join("fixtures").join(name)
}

/// The folder of real camera images: `$ROVVISION_DATA`, or
/// `../shared/data` beside the checkout when that is unset or empty (CI
/// has it there).
pub fn data_root() -> PathBuf {
    match std::env::var_os("ROVVISION_DATA") {
        Some(dir) if !dir.is_empty() => PathBuf::from(dir),
        _ => repo().join("..").join("shared").join("data"),
    }
}

/// Whether `ROVVISION_REQUIRE_DATA` asks for the real images (set to
/// anything but empty or `0`; CI sets it to 1).
pub fn data_required() -> bool {
    std::env::var_os("ROVVISION_REQUIRE_DATA").is_some_and(|v| !v.is_empty() && v != "0")
}

/// `<data root>/<sub>` (see [`data_root`]) when it is a directory. When it
/// is not, the calling test should return at once: this prints a notice
/// to stderr and gives `None`, or, with `ROVVISION_REQUIRE_DATA=1`,
/// panics naming the path, so CI cannot skip the real-data tests
/// silently.
pub fn real_data(sub: &str) -> Option<PathBuf> {
    let dir = data_root().join(sub);
    if dir.is_dir() {
        return Some(dir);
    }
    let thread = std::thread::current();
    let test = thread
        .name()
        .filter(|n| *n != "main")
        .unwrap_or("real-data test");
    let path = dir.display();
    if data_required() {
        panic!(
            "{test}: real images not found at {path}, and ROVVISION_REQUIRE_DATA is set: \
             set ROVVISION_DATA=<dir> to the folder holding {sub}/ (or put shared/data \
             beside the checkout), or unset ROVVISION_REQUIRE_DATA to skip"
        );
    }
    // Written to the process's stderr, not through eprintln!, which the
    // test harness captures for passing tests: the notice must show in a
    // plain `cargo test`.
    use std::io::Write;
    let _ = writeln!(
        std::io::stderr(),
        "skipped: {test}: real images not found at {path}; set ROVVISION_DATA=<dir> \
         (or put shared/data beside the checkout) to run it"
    );
    None
}

pub fn run(args: &[&str]) -> Output {
    Command::new(bin())
        .args(args)
        .output()
        .expect("binary runs")
}

pub fn run_os(args: &[&std::ffi::OsStr]) -> Output {
    Command::new(bin())
        .args(args)
        .output()
        .expect("binary runs")
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Asserts the exit code and that stderr is one clear line (no panic).
pub fn assert_fails(o: &Output, code: i32, needle: &str) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(code), "stderr: {err}");
    assert!(!err.contains("panicked"), "panic: {err}");
    assert_eq!(
        err.trim_end().lines().count(),
        1,
        "one line expected: {err}"
    );
    assert!(
        err.to_lowercase().contains(&needle.to_lowercase()),
        "'{needle}' not in: {err}"
    );
}

/// Blue-green water with a light module face below the edge a-b, its sides
/// running straight down to the bottom of the frame.
pub fn face_below_edge(w: i32, h: i32, a: (i32, i32), b: (i32, i32)) -> Mat {
    let mut img =
        Mat::new_rows_cols_with_default(h, w, core::CV_8UC3, Scalar::new(120.0, 90.0, 20.0, 0.0))
            .unwrap();
    let pts: Vector<Point> = [
        Point::new(a.0, a.1),
        Point::new(b.0, b.1),
        Point::new(b.0, h + 50),
        Point::new(a.0, h + 50),
    ]
    .into_iter()
    .collect();
    let mut polys: Vector<Vector<Point>> = Vector::new();
    polys.push(pts);
    imgproc::fill_poly(
        &mut img,
        &polys,
        Scalar::new(150.0, 170.0, 180.0, 0.0),
        imgproc::LINE_AA,
        0,
        Point::new(0, 0),
    )
    .unwrap();
    img
}

pub fn write_image(path: &Path, img: &Mat) {
    assert!(imgcodecs::imwrite_def(path.to_str().unwrap(), img).unwrap());
}

pub fn json(o: &Output) -> serde_json::Value {
    serde_json::from_slice(&o.stdout)
        .unwrap_or_else(|e| panic!("bad JSON ({e}): {}", String::from_utf8_lossy(&o.stdout)))
}

/// Every number in a JSON value is finite (serde_json cannot hold NaN, so
/// this checks that nothing was written as null where a number belongs
/// by walking the known numeric fields).
pub fn assert_guidance_shape(v: &serde_json::Value) {
    for key in [
        "frame",
        "pts_ms",
        "lines",
        "rotation",
        "maneuver",
        "vanishing_point",
        "translation",
        "labels",
        "suggestion",
    ] {
        assert!(v.get(key).is_some(), "missing {key} in {v}");
    }
    let lines = &v["lines"];
    assert!(lines["hough"].is_u64() && lines["merged"].is_u64());
    let by_class: Vec<u64> = lines["by_class"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_u64().unwrap())
        .collect();
    assert_eq!(by_class.len(), 6);
    let items = lines["items"].as_array().unwrap();
    assert_eq!(items.len() as u64, lines["merged"].as_u64().unwrap());
    assert_eq!(by_class.iter().sum::<u64>(), items.len() as u64);
    for it in items {
        let rho = it[0].as_f64().unwrap();
        let theta = it[1].as_f64().unwrap();
        let class = it[2].as_u64().unwrap();
        assert!(
            rho >= 0.0
                && (0.0..std::f64::consts::TAU + 1e-4).contains(&theta)
                && (1..=6).contains(&class),
            "{it}"
        );
    }
    if !v["rotation"].is_null() {
        let r = &v["rotation"];
        let psi = r["psi_deg"].as_f64().unwrap();
        assert!((r["yaw_correction_deg"].as_f64().unwrap() + psi).abs() < 1e-6);
        assert!(["left", "right", "hold"].contains(&r["direction"].as_str().unwrap()));
        let a = r["image_angle_deg"].as_f64().unwrap();
        assert!(a > -90.0 && a <= 90.0);
        assert!((1..=3).contains(&r["reference_line"]["class"].as_u64().unwrap()));
        assert!(!v["maneuver"].is_null() && !v["translation"].is_null());
    } else {
        assert_eq!(v["suggestion"], "search");
    }
    if !v["vanishing_point"].is_null() {
        assert!(
            v["vanishing_point"]["x"].as_f64().is_some()
                && v["vanishing_point"]["y"].as_f64().is_some()
        );
    }
    for l in v["labels"].as_array().unwrap() {
        let b: Vec<i64> = l["bbox"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_i64().unwrap())
            .collect();
        assert!(b.len() == 4 && b[2] > 0 && b[3] > 0);
    }
    let s = v["suggestion"].as_str().unwrap();
    assert!([
        "rotate_left",
        "rotate_right",
        "move_left",
        "move_right",
        "hold",
        "search"
    ]
    .contains(&s));
}

/// The fixture clip looped `loops` times into an MPEG-4 clip at `path`:
/// long enough to interrupt or kill mid-run.
pub fn looped_fixture(path: &Path, loops: usize) {
    use rovvision::video::{Codec, VideoOut, VideoSource};
    let mut src = VideoSource::open(&fixture("module_sweep.mp4")).unwrap();
    let (mut frames, mut m) = (Vec::new(), Mat::default());
    while src.next_frame().is_some() {
        if src.retrieve(&mut m).unwrap() {
            frames.push(m.clone());
        }
    }
    let i = src.info().clone();
    let mut out = VideoOut::create(path, 24.0, i.width, i.height, Codec::Mpeg4).unwrap();
    for _ in 0..loops {
        for f in &frames {
            out.write(f).unwrap();
        }
    }
    out.finish().unwrap();
}

/// Whether Tesseract's English model is installed: the plate-reading
/// tests skip without it (CI's setup installs it).
pub fn can_read_plates() -> bool {
    rovvision::stages::plate_text::unavailable().is_none()
}

/// A 1280x720 PNG at `path`: a clean yellow plate reading "HV 07" at
/// (500, 300, 280, 90) on a dark surface.
pub fn drawn_plate_png(path: &Path) {
    let mut img = Mat::new_rows_cols_with_default(
        720,
        1280,
        core::CV_8UC3,
        Scalar::new(70.0, 60.0, 50.0, 0.0),
    )
    .unwrap();
    imgproc::rectangle(
        &mut img,
        core::Rect::new(500, 300, 280, 90),
        Scalar::new(40.0, 200.0, 220.0, 0.0),
        -1,
        imgproc::LINE_8,
        0,
    )
    .unwrap();
    imgproc::put_text(
        &mut img,
        "HV 07",
        Point::new(530, 370),
        imgproc::FONT_HERSHEY_SIMPLEX,
        2.0,
        Scalar::all(20.0),
        5,
        imgproc::LINE_AA,
        false,
    )
    .unwrap();
    assert!(imgcodecs::imwrite_def(path.to_str().unwrap(), &img).unwrap());
}
