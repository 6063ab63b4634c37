//! Times the synthetic renderer (one clip of each scenario, 5 frames).
use rovvision::synth::{make_clip, ClipSpec, Scenario};
use std::time::Instant;
fn main() -> anyhow::Result<()> {
    let spec = ClipSpec {
        width: 1280,
        height: 720,
        hfov_deg: 60.0,
        tilt_deg: 45.0,
        frames: 5,
    };
    for s in Scenario::ALL {
        let t = Instant::now();
        let clip = make_clip(s, spec, 3)?;
        let made = t.elapsed();
        let t = Instant::now();
        for i in 0..5 {
            clip.render_frame(i)?;
        }
        println!(
            "{}: make {:?}, render {:?}/frame",
            s.name(),
            made,
            t.elapsed() / 5
        );
    }
    Ok(())
}
