//! The real-frame metrics of tests/real_frames.rs on fixed halves, to
//! tune on one half and report the other (docs/results.md, "Real frames").
//!
//!     cargo run --release --example real_eval -- [yud|transdec|both] [DATA] [-v] [--without NAME]
//!
//! York Urban (`yud-train`): the photographs sorted by file name, even
//! index (0, 2, ...) the tuning half "A", odd index the held-out half "B".
//! TRANSDEC (`transdec-dev`): frame number mod 4 = 0 the tuning half "A",
//! mod 4 = 2 the held-out half "B". Per-item lines go to stderr with
//! `-v`; the summary and the time per frame to stdout.

use anyhow::{Context, Result};
use opencv::imgcodecs;
use rovvision::geometry::direction_error_deg;
use rovvision::params::{Departures, Params};
use rovvision::pipeline::Pipeline;
use rovvision::pipeline::StageTimings;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::time::Instant;

fn load(path: &Path) -> Result<opencv::core::Mat> {
    Ok(imgcodecs::imread(
        path.to_str().context("path")?,
        imgcodecs::IMREAD_COLOR,
    )?)
}

fn stats(mut e: Vec<f64>) -> String {
    if e.is_empty() {
        return "none".into();
    }
    e.sort_by(f64::total_cmp);
    let n = e.len();
    let mean = e.iter().sum::<f64>() / n as f64;
    format!(
        "n {n:2} median {:.2} mean {:.2} p75 {:.2} max {:.2}",
        e[n / 2],
        mean,
        e[n * 3 / 4],
        e[n - 1]
    )
}

fn yud(dir: &Path, verbose: bool) -> Result<()> {
    let mut gt: Vec<Value> = serde_json::from_str(&std::fs::read_to_string(dir.join("gt.json"))?)?;
    gt.sort_by(|a, b| a["image"].as_str().cmp(&b["image"].as_str()));
    let mut params = Params::default();
    params.camera.hfov_deg = 50.7;
    params.departures = departures();
    let pipeline = Pipeline::new(params);
    let (mut halves, mut missing) = ([Vec::new(), Vec::new()], [0, 0]);
    let mut all = Vec::new();
    let mut seconds = 0.0;
    let mut stages = [0.0; 7];
    for (i, entry) in gt.iter().enumerate() {
        let name = entry["image"].as_str().context("image")?;
        let img = load(&dir.join(name))?;
        let clock = Instant::now();
        let a = pipeline.analyze(&img)?;
        seconds += clock.elapsed().as_secs_f64();
        add(&mut stages, &a.timings);
        let Some(vp) = a.vanishing_point else {
            missing[i % 2] += 1;
            if verbose {
                eprintln!("yud {name} half {} none", "AB".as_bytes()[i % 2] as char);
            }
            continue;
        };
        let f = entry["f"].as_f64().context("f")?;
        let (cx, cy) = (
            entry["cx"].as_f64().context("cx")?,
            entry["cy"].as_f64().context("cy")?,
        );
        let z = entry["zenith"].as_u64().unwrap_or(1) as usize;
        let t: Vec<f64> = entry["vps"][z]
            .as_array()
            .context("vps")?
            .iter()
            .filter_map(|x| x.as_f64())
            .collect();
        let err = direction_error_deg(vp, f, (cx, cy), [t[0], t[1], t[2]]);
        if verbose {
            let verticals = a.lines.iter().filter(|l| l.class.is_vertical()).count();
            eprintln!(
                "yud {name} half {} err {err:.3} vp ({:.0}, {:.0}) verticals {verticals}",
                "AB".as_bytes()[i % 2] as char,
                vp.x,
                vp.y
            );
        }
        halves[i % 2].push(err);
        all.push(err);
    }
    for (k, h) in halves.iter().enumerate() {
        println!(
            "yud half {} ({}): {} missing {}",
            "AB".as_bytes()[k] as char,
            ["tune", "held out"][k],
            stats(h.clone()),
            missing[k]
        );
    }
    println!("yud all: {}", stats(all));
    println!(
        "yud time per frame {:.1} ms ({})",
        1000.0 * seconds / gt.len() as f64,
        per_stage(&stages, gt.len())
    );
    Ok(())
}

fn transdec(dir: &Path, verbose: bool) -> Result<()> {
    let ann: Vec<Value> =
        serde_json::from_str(&std::fs::read_to_string(dir.join("annotations.json"))?)?;
    let pipeline = Pipeline::new(Params {
        departures: departures(),
        ..Default::default()
    });
    let (mut posts, mut hits, mut frames, mut answered) = ([0; 2], [0; 2], [0; 2], [0; 2]);
    // The pool holds no text plates: a frame with a label box has a false one.
    let mut labelled = [0; 2];
    let mut seconds = 0.0;
    let mut stages = [0.0; 7];
    for entry in &ann {
        let name = entry["image"].as_str().context("image")?;
        let num: u32 = name.trim_end_matches(".jpg").parse()?;
        let half = ((num % 4) / 2) as usize;
        frames[half] += 1;
        let img = load(&dir.join(name))?;
        let clock = Instant::now();
        let a = pipeline.analyze(&img);
        seconds += clock.elapsed().as_secs_f64();
        let Ok(a) = a else {
            continue;
        };
        add(&mut stages, &a.timings);
        answered[half] += 1;
        if !a.labels.is_empty() {
            labelled[half] += 1;
            if verbose {
                eprintln!(
                    "transdec {name} false labels {:?}",
                    a.labels.iter().map(|l| l.bbox()).collect::<Vec<_>>()
                );
            }
        }
        for obj in entry["objects"].as_array().context("objects")? {
            if obj["name"] != "qual_gate" {
                continue;
            }
            let b: Vec<f64> = obj["bbox"]
                .as_array()
                .context("bbox")?
                .iter()
                .filter_map(|x| x.as_f64())
                .collect();
            if b[3] < 60.0 {
                continue;
            }
            posts[half] += 1;
            let y = b[1] + b[3] / 2.0;
            let hit = a.lines.iter().filter(|l| l.class.is_vertical()).any(|l| {
                let (c, s) = l.line().normal();
                let x = (l.line().rho - y * s) / c;
                x >= b[0] - 4.0 && x <= b[0] + b[2] + 4.0
            });
            if hit {
                hits[half] += 1;
            }
            if verbose {
                eprintln!(
                    "transdec {name} half {} post {:?} {}",
                    "AB".as_bytes()[half] as char,
                    b,
                    if hit { "hit" } else { "MISS" }
                );
            }
        }
    }
    for k in 0..2 {
        println!(
            "transdec half {} ({}): posts hit {}/{} ({:.1}%), frames answered {}/{}, with a (false) label box {}",
            "AB".as_bytes()[k] as char,
            ["tune", "held out"][k],
            hits[k],
            posts[k],
            100.0 * hits[k] as f64 / posts[k].max(1) as f64,
            answered[k],
            frames[k],
            labelled[k]
        );
    }
    let (h, p) = (hits[0] + hits[1], posts[0] + posts[1]);
    println!(
        "transdec all: posts hit {h}/{p} ({:.1}%)",
        100.0 * h as f64 / p.max(1) as f64
    );
    println!(
        "transdec time per frame {:.1} ms ({})",
        1000.0 * seconds / ann.len() as f64,
        per_stage(&stages, ann.len())
    );
    Ok(())
}

fn add(sum: &mut [f64; 7], t: &StageTimings) {
    for (s, v) in sum.iter_mut().zip(t.values()) {
        *s += v;
    }
}

/// Mean ms per stage.
fn per_stage(sum: &[f64; 7], n: usize) -> String {
    StageTimings::NAMES
        .iter()
        .zip(sum)
        .map(|(name, s)| format!("{name} {:.1}", 1000.0 * s / n as f64))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Every departure but those named by `--without NAME` (repeatable).
fn departures() -> Departures {
    let args: Vec<String> = std::env::args().collect();
    let mut d = Departures::all();
    for w in args.windows(2).filter(|w| w[0] == "--without") {
        d = d.without(Departures::by_name(&w[1]).expect("a departure's name"));
    }
    d
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let verbose = args.iter().any(|a| a == "-v");
    let mut rest: Vec<&String> = Vec::new();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        if a == "--without" {
            it.next();
        } else if a != "-v" {
            rest.push(a);
        }
    }
    let which = rest.first().map(|s| s.as_str()).unwrap_or("both");
    let data = rest
        .get(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/work/shared/data"));
    if which != "transdec" {
        yud(&data.join("yud-train"), verbose)?;
    }
    if which != "yud" {
        transdec(&data.join("transdec-dev"), verbose)?;
    }
    Ok(())
}
