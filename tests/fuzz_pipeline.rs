//! Property test of the whole per-frame pipeline on arbitrary images:
//! sizes 1..=300 x 1..=300, 1, 3 or 4 channels, 8U, 16U or 32F pixels,
//! and noise, constant, stripes, random lines, or a module face with a
//! text label for content.
//!
//! For every image, `Pipeline::analyze` returns `Ok` (it is documented to
//! take any size, depth and channel count: nothing here is a reason to
//! fail, so an `Err` fails the test like a panic does), every number in
//! the analysis is finite, the guidance JSON line has no null where a number
//! belongs, and every label box lies inside the frame.
//!
//! CI runs 64 cases. A longer run, in release mode:
//!
//!     PROPTEST_CASES=5000 cargo test --release --test fuzz_pipeline
//!
//! A failing case is shrunk and printed, and its seed saved under
//! proptest-regressions/ so that later runs try it first.

mod common;

use opencv::core::{self, Mat, Point, Scalar};
use opencv::imgproc;
use opencv::prelude::*;
use proptest::prelude::*;
use rovvision::params::Params;
use rovvision::pipeline::{FrameAnalysis, Pipeline};
use rovvision::report::GuidanceLine;
use serde_json::Value;

#[derive(Clone, Copy, Debug)]
enum Depth {
    U8,
    U16,
    F32,
}

/// One drawn line: end points, thickness and BGR colour.
type DrawnLine = ((i32, i32), (i32, i32), u8, [u8; 3]);

#[derive(Clone, Debug)]
enum Content {
    /// Independent random values per pixel and channel.
    Noise(u64),
    /// One value everywhere (per channel).
    Constant([u8; 3]),
    /// Bands `period` px apart, `angle` degrees from vertical.
    Stripes {
        period: u32,
        angle: f64,
        a: [u8; 3],
        b: [u8; 3],
    },
    /// Random anti-aliased lines, some reaching outside the frame.
    Lines {
        background: [u8; 3],
        lines: Vec<DrawnLine>,
    },
    /// 32F only: values outside [0, 1], infinities and NaN (other depths
    /// get noise).
    WildFloats(u64),
    /// A light module face below the edge a-b in water (rotation,
    /// translation), with a text label on it at `label` (label boxes).
    Module {
        a: (i32, i32),
        b: (i32, i32),
        label: (i32, i32, f64),
    },
}

#[derive(Clone, Debug)]
struct Image {
    width: i32,
    height: i32,
    channels: i32,
    depth: Depth,
    content: Content,
}

fn colour() -> impl Strategy<Value = [u8; 3]> {
    any::<[u8; 3]>()
}

fn content(width: i32, height: i32) -> impl Strategy<Value = Content> {
    let point = (-50..width + 50, -50..height + 50);
    prop_oneof![
        any::<u64>().prop_map(Content::Noise),
        colour().prop_map(Content::Constant),
        (2u32..80, -90.0f64..90.0, colour(), colour()).prop_map(|(period, angle, a, b)| {
            Content::Stripes {
                period,
                angle,
                a,
                b,
            }
        }),
        (
            colour(),
            prop::collection::vec((point.clone(), point, 1u8..6, colour()), 1..10)
        )
            .prop_map(|(background, lines)| Content::Lines { background, lines }),
        any::<u64>().prop_map(Content::WildFloats),
        (
            (-20..width / 2, 0..height),
            (width / 2..width + 20, 0..height),
            (0..width.max(1), 0..height.max(1), 0.2f64..2.0)
        )
            .prop_map(|(a, b, label)| Content::Module { a, b, label }),
    ]
}

fn image() -> impl Strategy<Value = Image> {
    (
        1i32..=300,
        1i32..=300,
        prop_oneof![Just(1), Just(3), Just(4)],
        prop_oneof![Just(Depth::U8), Just(Depth::U16), Just(Depth::F32)],
    )
        .prop_flat_map(|(width, height, channels, depth)| {
            content(width, height).prop_map(move |content| Image {
                width,
                height,
                channels,
                depth,
                content,
            })
        })
}

fn xorshift(state: &mut u64) -> u64 {
    *state ^= *state << 13;
    *state ^= *state >> 7;
    *state ^= *state << 17;
    *state
}

fn scalar(c: [u8; 3]) -> Scalar {
    Scalar::new(c[0] as f64, c[1] as f64, c[2] as f64, 0.0)
}

/// The image as an OpenCV Mat of its size, channel count and depth.
fn render(img: &Image) -> Mat {
    let (w, h, n) = (img.width, img.height, img.channels);
    let typ = |depth| core::CV_MAKETYPE(depth, n);
    let noise = |seed: u64, depth: Depth, wild: bool| -> Mat {
        let mut s = seed | 1;
        match depth {
            Depth::U8 => {
                let mut m =
                    Mat::new_rows_cols_with_default(h, w, typ(core::CV_8U), Scalar::all(0.0))
                        .unwrap();
                for v in m.data_typed_mut::<u8>().unwrap_or(&mut []) {
                    *v = xorshift(&mut s) as u8;
                }
                m
            }
            Depth::U16 => {
                let mut m =
                    Mat::new_rows_cols_with_default(h, w, typ(core::CV_16U), Scalar::all(0.0))
                        .unwrap();
                for v in m.data_typed_mut::<u16>().unwrap_or(&mut []) {
                    *v = xorshift(&mut s) as u16;
                }
                m
            }
            Depth::F32 => {
                let mut m =
                    Mat::new_rows_cols_with_default(h, w, typ(core::CV_32F), Scalar::all(0.0))
                        .unwrap();
                for v in m.data_typed_mut::<f32>().unwrap_or(&mut []) {
                    let r = xorshift(&mut s);
                    *v = if wild {
                        match r % 50 {
                            0 => f32::NAN,
                            1 => f32::INFINITY,
                            2 => f32::NEG_INFINITY,
                            _ => (r >> 11) as f32 / (1u64 << 53) as f32 * 5.0 - 2.0,
                        }
                    } else {
                        (r >> 40) as f32 / (1u64 << 24) as f32
                    };
                }
                m
            }
        }
    };
    // Structured content is drawn in 8-bit BGR, then converted.
    let bgr = match &img.content {
        Content::Noise(seed) => return noise(*seed, img.depth, false),
        Content::WildFloats(seed) => return noise(*seed, img.depth, true),
        Content::Constant(c) => {
            Mat::new_rows_cols_with_default(h, w, core::CV_8UC3, scalar(*c)).unwrap()
        }
        Content::Stripes {
            period,
            angle,
            a,
            b,
        } => {
            let mut m = Mat::new_rows_cols_with_default(h, w, core::CV_8UC3, scalar(*a)).unwrap();
            let (sin, cos) = angle.to_radians().sin_cos();
            for y in 0..h {
                for x in 0..w {
                    let d = x as f64 * cos + y as f64 * sin;
                    if (d / *period as f64).rem_euclid(2.0) >= 1.0 {
                        *m.at_2d_mut::<core::Vec3b>(y, x).unwrap() = core::Vec3b::from(*b);
                    }
                }
            }
            m
        }
        Content::Module { a, b, label } => {
            let mut m = common::face_below_edge(w, h, *a, *b);
            let (x, y, size) = *label;
            let text_w = (size * 60.0) as i32;
            let text_h = (size * 14.0) as i32;
            imgproc::rectangle(
                &mut m,
                core::Rect::new(x - 4, y - text_h - 4, text_w + 8, text_h + 8),
                Scalar::new(40.0, 200.0, 230.0, 0.0),
                -1,
                imgproc::LINE_8,
                0,
            )
            .unwrap();
            imgproc::put_text(
                &mut m,
                "V-12",
                Point::new(x, y),
                imgproc::FONT_HERSHEY_SIMPLEX,
                size,
                Scalar::all(10.0),
                ((size * 2.0) as i32).max(1),
                imgproc::LINE_AA,
                false,
            )
            .unwrap();
            m
        }
        Content::Lines { background, lines } => {
            let mut m =
                Mat::new_rows_cols_with_default(h, w, core::CV_8UC3, scalar(*background)).unwrap();
            for (p, q, thickness, c) in lines {
                imgproc::line(
                    &mut m,
                    Point::new(p.0, p.1),
                    Point::new(q.0, q.1),
                    scalar(*c),
                    *thickness as i32,
                    imgproc::LINE_AA,
                    0,
                )
                .unwrap();
            }
            m
        }
    };
    let chans = match n {
        1 => convert(&bgr, imgproc::COLOR_BGR2GRAY),
        4 => convert(&bgr, imgproc::COLOR_BGR2BGRA),
        _ => bgr,
    };
    let (depth, scale) = match img.depth {
        Depth::U8 => return chans,
        Depth::U16 => (core::CV_16U, 257.0),
        Depth::F32 => (core::CV_32F, 1.0 / 255.0),
    };
    let mut out = Mat::default();
    chans.convert_to(&mut out, depth, scale, 0.0).unwrap();
    out
}

fn convert(m: &Mat, code: i32) -> Mat {
    let mut out = Mat::default();
    imgproc::cvt_color_def(m, &mut out, code).unwrap();
    out
}

/// Every number the analysis holds is finite (the JSON writer would hide
/// a NaN as 0, so the analysis itself is checked).
fn assert_finite(a: &FrameAnalysis) -> Result<(), TestCaseError> {
    let mut nums = Vec::new();
    for l in &a.lines {
        let s = &l.segment;
        nums.extend([
            s.line.rho,
            s.line.theta,
            s.start.x,
            s.start.y,
            s.end.x,
            s.end.y,
        ]);
        nums.push(l.votes);
    }
    if let Some(r) = &a.rotation {
        let s = &r.reference.segment;
        nums.extend([r.image_angle_deg, r.psi_deg, r.yaw_correction_deg]);
        nums.extend([
            s.line.rho,
            s.line.theta,
            s.start.x,
            s.start.y,
            s.end.x,
            s.end.y,
        ]);
    }
    if let Some(m) = &a.maneuver {
        nums.extend([m.sway_m, m.turn_deg]);
    }
    if let Some(p) = a.vanishing_point {
        nums.extend([p.x, p.y]);
    }
    if let Some(t) = &a.translation {
        nums.extend([t.offset_px, t.target.x, t.target.y]);
        nums.extend(t.offset_m);
    }
    for (i, v) in nums.iter().enumerate() {
        prop_assert!(v.is_finite(), "number {} of the analysis is {}", i, v);
    }
    Ok(())
}

/// Nulls only where the format allows them (the optional top-level
/// objects, a label's text and its confidence).
fn assert_no_stray_null(v: &Value, path: &str) -> Result<(), TestCaseError> {
    match v {
        Value::Null => prop_assert!(
            ["rotation", "maneuver", "vanishing_point", "translation"]
                .iter()
                .any(|k| path == format!(".{k}"))
                || (path.starts_with(".labels[")
                    && (path.ends_with("].text") || path.ends_with("].text_confidence"))),
            "null at {}",
            path
        ),
        Value::Number(n) => {
            prop_assert!(n.as_f64().is_some_and(f64::is_finite), "{} at {}", n, path)
        }
        Value::Array(items) => {
            for (i, x) in items.iter().enumerate() {
                assert_no_stray_null(x, &format!("{path}[{i}]"))?;
            }
        }
        Value::Object(map) => {
            for (k, x) in map {
                assert_no_stray_null(x, &format!("{path}.{k}"))?;
            }
        }
        _ => {}
    }
    Ok(())
}

fn cases() -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(64)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(), ..ProptestConfig::default() })]

    #[test]
    fn any_image_gives_a_finite_analysis_with_labels_inside(img in image()) {
        let mat = render(&img);
        prop_assert_eq!((mat.cols(), mat.rows(), mat.channels()), (img.width, img.height, img.channels));
        let pipeline = Pipeline::new(Params::default());
        let a = match pipeline.analyze(&mat) {
            Ok(a) => a,
            Err(e) => return Err(TestCaseError::fail(format!("analyze failed: {e:#}"))),
        };
        prop_assert_eq!((a.width as i32, a.height as i32), (img.width, img.height));
        assert_finite(&a)?;
        let text = serde_json::to_string(&GuidanceLine::new(0, 0.0, &a)).unwrap();
        prop_assert!(!text.contains("NaN") && !text.contains("inf"), "{}", text);
        let v: Value = serde_json::from_str(&text).unwrap();
        assert_no_stray_null(&v, "")?;
        for l in v["labels"].as_array().unwrap() {
            let b: Vec<i64> = l["bbox"].as_array().unwrap().iter().map(|x| x.as_i64().unwrap()).collect();
            prop_assert!(
                b[0] >= 0 && b[1] >= 0 && b[2] > 0 && b[3] > 0
                    && b[0] + b[2] <= img.width as i64 && b[1] + b[3] <= img.height as i64,
                "label {:?} outside the {}x{} frame", b, img.width, img.height
            );
        }
    }
}
