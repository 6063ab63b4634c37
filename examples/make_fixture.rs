//! Renders the bundled fixture clip (and larger test clips) with ground truth.
//!
//!     cargo run --release --example make_fixture -- fixtures/module_sweep.mp4
//!     cargo run --release --example make_fixture -- /tmp/sweep1080.mp4 --height 1080
//!
//! Writes VIDEO and VIDEO with extension .gt.jsonl (docs/format.md section 7). The
//! trajectory: a rotation sweep (psi +12 to -12 degrees), a lateral sweep
//! (-0.6 to +0.6 m) square on, then a squared-up, centred hold.

use anyhow::{bail, Context, Result};
use opencv::core::Size;
use opencv::prelude::*;
use opencv::videoio::VideoWriter;
use rovvision::scene::{render, SceneSpec};
use std::io::Write;

/// (psi_deg, lateral_m) of frame `i` of `n`.
fn pose(i: usize, n: usize) -> (f64, f64) {
    let (a, b) = (n * 5 / 12, n * 9 / 12);
    if i < a {
        let t = i as f64 / (a - 1).max(1) as f64;
        (12.0 - 24.0 * t, 0.0)
    } else if i < b {
        let t = (i - a) as f64 / (b - a - 1).max(1) as f64;
        (0.0, -0.6 + 1.2 * t)
    } else {
        (0.3, 0.05)
    }
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(out) = args.first() else {
        bail!("usage: make_fixture OUT.mp4 [--height H] [--frames N] [--fps F]");
    };
    let get = |name: &str, default: f64| -> Result<f64> {
        match args.iter().position(|a| a == name) {
            Some(i) => args
                .get(i + 1)
                .context("missing value")?
                .parse()
                .context("bad number"),
            None => Ok(default),
        }
    };
    let height = get("--height", 720.0)? as u32;
    let width = (height as f64 * 16.0 / 9.0).round() as u32 & !1;
    let frames = get("--frames", 48.0)? as usize;
    let fps = get("--fps", 12.0)?;
    let fourcc = VideoWriter::fourcc('m', 'p', '4', 'v')?;
    let mut writer = VideoWriter::new(
        out,
        fourcc,
        fps,
        Size::new(width as i32, height as i32),
        true,
    )?;
    if !writer.is_opened()? {
        bail!("cannot write {out}");
    }
    let gt_path = std::path::Path::new(out).with_extension("gt.jsonl");
    let mut gt = std::io::BufWriter::new(std::fs::File::create(&gt_path)?);
    for i in 0..frames {
        let (psi, lateral) = pose(i, frames);
        let spec = SceneSpec {
            width,
            height,
            psi_deg: psi,
            lateral_m: lateral,
            seed: i as u64 + 1,
            ..SceneSpec::default()
        };
        let (img, truth) = render(&spec)?;
        writer.write(&img)?;
        let mut v = serde_json::to_value(&truth)?;
        v["frame"] = serde_json::json!(i);
        v["pts_ms"] = serde_json::json!(i as f64 * 1000.0 / fps);
        writeln!(gt, "{}", serde_json::to_string(&v)?)?;
    }
    writer.release()?;
    gt.flush()?;
    eprintln!(
        "wrote {out} and {} ({frames} frames, {width}x{height})",
        gt_path.display()
    );
    Ok(())
}
