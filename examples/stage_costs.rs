//! Times the pipeline's stage groups on one image, 50 rounds,
//! single-threaded, through the pipeline's trace hook (the same chain
//! `guide` runs):
//!
//!     cargo run --release --example stage_costs -- IMAGE
use anyhow::Context;
use opencv::core;
use opencv::imgcodecs;
use rovvision::params::Params;
use rovvision::pipeline::{Pipeline, StageTimings, Trace};
use std::collections::BTreeMap;

/// Sums each stage group's time over the rounds.
#[derive(Default)]
struct Timings(BTreeMap<&'static str, f64>);

impl Trace for Timings {
    fn timing(&mut self, stage: &'static str, seconds: f64) {
        *self.0.entry(stage).or_default() += seconds;
    }
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let input = args.first().context("IMAGE")?;
    core::set_num_threads(1)?;
    let img = imgcodecs::imread_def(input)?;
    let pipeline = Pipeline::new(Params::default());
    let rounds = 50;
    let mut timings = Timings::default();
    for _ in 0..rounds {
        pipeline.analyze_traced(&img, None, &mut timings)?;
    }
    for name in StageTimings::NAMES {
        let ms = timings.0.get(name).copied().unwrap_or(0.0) * 1000.0 / rounds as f64;
        println!("{name:<24} {ms:>7.3} ms");
    }
    Ok(())
}
