//! The pipeline on real camera frames from `$ROVVISION_DATA` (default
//! ../shared/data beside the checkout): no failure, no non-finite output,
//! no guidance invented from noise, and near-vertical lines found on the
//! TRANSDEC gate posts. Without the images each test prints a notice and
//! passes, unless ROVVISION_REQUIRE_DATA=1 (as in CI), when it fails.

mod common;

use common::real_data;
use opencv::imgcodecs;
use rovvision::geometry::direction_error_deg;
use rovvision::params::Params;
use rovvision::pipeline::Pipeline;
use rovvision::report::GuidanceLine;
use serde_json::Value;

fn load(path: &std::path::Path) -> opencv::core::Mat {
    imgcodecs::imread(path.to_str().unwrap(), imgcodecs::IMREAD_COLOR).unwrap()
}

fn assert_all_finite(v: &Value, path: &str) {
    match v {
        Value::Number(n) => assert!(n.as_f64().unwrap().is_finite(), "{path}"),
        Value::Array(a) => a.iter().for_each(|x| assert_all_finite(x, path)),
        Value::Object(o) => o.values().for_each(|x| assert_all_finite(x, path)),
        _ => {}
    }
}

#[test]
fn transdec_frames_analyse_cleanly_and_find_gate_posts() {
    let Some(dir) = real_data("transdec-dev") else {
        return;
    };
    let ann: Vec<Value> =
        serde_json::from_str(&std::fs::read_to_string(dir.join("annotations.json")).unwrap())
            .unwrap();
    let pipeline = Pipeline::new(Params::default());
    let (mut posts, mut posts_hit, mut guided) = (0, 0, 0);
    // The pool holds no text plates: every label box is a false one.
    let mut labelled = 0;
    for entry in &ann {
        let name = entry["image"].as_str().unwrap();
        let img = load(&dir.join(name));
        let a = pipeline
            .analyze(&img)
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        let v = serde_json::to_value(GuidanceLine::new(0, 0.0, &a)).unwrap();
        assert_all_finite(&v, name);
        common::assert_guidance_shape(&v);
        if a.rotation.is_some() {
            guided += 1;
        }
        if !a.labels.is_empty() {
            labelled += 1;
        }
        for obj in entry["objects"].as_array().unwrap() {
            if obj["name"] != "qual_gate" {
                continue;
            }
            let b: Vec<f64> = obj["bbox"]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect();
            if b[3] < 60.0 {
                continue;
            }
            posts += 1;
            let y = b[1] + b[3] / 2.0;
            let hit = a.lines.iter().filter(|l| l.class.is_vertical()).any(|l| {
                let (c, s) = l.line().normal();
                let x = (l.line().rho - y * s) / c;
                x >= b[0] - 4.0 && x <= b[0] + b[2] + 4.0
            });
            if hit {
                posts_hit += 1;
            }
        }
    }
    let hit_rate = posts_hit as f64 / posts as f64;
    let guided_rate = guided as f64 / ann.len() as f64;
    let labelled_rate = labelled as f64 / ann.len() as f64;
    eprintln!("transdec-dev: {} frames, gate posts with a near-vertical line: {posts_hit}/{posts} ({:.1}%), frames with a reference edge: {guided} ({:.1}%), frames with a (false) label box: {labelled} ({:.1}%)", ann.len(), 100.0 * hit_rate, 100.0 * guided_rate, 100.0 * labelled_rate);
    assert!(posts > 50);
    // 88.9% (168 of 189) before departure 53, 92.1% (174) with it (half
    // B, held out from its tuning: 93.3%; `examples/real_eval.rs`).
    assert!(hit_rate >= 0.9, "post hit rate {hit_rate}");
    // Measured 12.0% when set: 28 frames, mostly white bin covers and
    // target boards (15.8% for the previous round's text boxes, 21.4%
    // before plates had to be level rectangles).
    assert!(labelled_rate <= 0.15, "false label rate {labelled_rate}");
}

#[test]
fn york_urban_photographs_analyse_cleanly() {
    let Some(dir) = real_data("yud-train") else {
        return;
    };
    let gt: Vec<Value> =
        serde_json::from_str(&std::fs::read_to_string(dir.join("gt.json")).unwrap()).unwrap();
    let mut params = Params::default();
    params.camera.hfov_deg = 50.7;
    let pipeline = Pipeline::new(params);
    let mut errors = Vec::new();
    for entry in &gt {
        let name = entry["image"].as_str().unwrap();
        let a = pipeline.analyze(&load(&dir.join(name))).unwrap();
        let v = serde_json::to_value(GuidanceLine::new(0, 0.0, &a)).unwrap();
        assert_all_finite(&v, name);
        if let Some(vp) = a.vanishing_point {
            let (f, cx, cy) = (
                entry["f"].as_f64().unwrap(),
                entry["cx"].as_f64().unwrap(),
                entry["cy"].as_f64().unwrap(),
            );
            let z = entry["zenith"].as_u64().unwrap_or(1) as usize;
            let t: Vec<f64> = entry["vps"][z]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect();
            errors.push(direction_error_deg(vp, f, (cx, cy), [t[0], t[1], t[2]]));
        }
    }
    errors.sort_by(f64::total_cmp);
    let median = errors.get(errors.len() / 2).copied().unwrap_or(f64::NAN);
    let p75 = errors
        .get(errors.len() * 3 / 4)
        .copied()
        .unwrap_or(f64::NAN);
    let mean = errors.iter().sum::<f64>() / errors.len() as f64;
    eprintln!(
        "yud-train: vertical VP found in {}/{} images, angular error median {median:.2} deg, mean {mean:.2} deg, 75th percentile {p75:.2} deg",
        errors.len(),
        gt.len()
    );
    // Regression gates: 48 of 51 found before departure 48, 50 with it,
    // 51 with the gradient segments (departure 52).
    assert!(
        errors.len() + 1 >= gt.len(),
        "VP found in only {} images",
        errors.len()
    );
    // 1.68 deg when set (the spherical estimator), 2.09 after the line
    // mask kept beams, 1.59 with the point refined on the strongest 64
    // vertical Hough lines, each fitted to its edge, 1.29 with frame-sized
    // mask blobs kept visible (departure 48), 0.59 on the gradient
    // segments (departure 52; half B, held out from its tuning, 0.57:
    // `examples/real_eval.rs`).
    assert!(
        median <= 0.8,
        "median vertical VP error {median:.2} deg > 0.8"
    );
    // 3.31 deg before departure 52, 1.19 with it.
    assert!(p75 <= 1.6, "75th percentile {p75:.2} deg > 1.6");
}
