//! Writes `guidance.vtt` and `guidance.srt` into a folder from a few
//! hand-made guidance lines (12 fps, 4 s), to look at the subtitles over a
//! clip without a run of `guide`:
//!
//!     cargo run --example subtitle_demo -- /tmp/subs
//!     ffmpeg -f lavfi -i testsrc=size=640x360:rate=12 -t 4 /tmp/t.mp4
//!     ffmpeg -ss 1 -i /tmp/t.mp4 -vf subtitles=/tmp/subs/guidance.srt -frames:v 1 /tmp/burn.png

use rovvision::report::TranslationJson;
use rovvision::report::{GuidanceLine, LabelJson, PointJson, ReferenceLineJson, RotationJson};
use rovvision::stages::rotation::Direction;
use rovvision::stages::suggestion::Suggestion;
use rovvision::subtitles::SubtitleWriter;

fn line(frame: u64, fps: f64, yaw: f64, offset_m: f64, s: Suggestion, plate: bool) -> GuidanceLine {
    let mut l: GuidanceLine = serde_json::from_str(r#"{"frame": 0}"#).expect("a bare line");
    l.frame = frame;
    l.pts_ms = frame as f64 * 1000.0 / fps;
    l.suggestion = s;
    if s != Suggestion::Search {
        l.rotation = Some(RotationJson {
            image_angle_deg: 0.0,
            psi_deg: -yaw,
            yaw_correction_deg: yaw,
            direction: Direction::of(yaw, 1.0),
            reference_line: ReferenceLineJson {
                rho: 300.0,
                theta: 1.57,
                class: 1,
                segment: [[0.0, 300.0], [600.0, 300.0]],
            },
            confidence: 0.9,
        });
        l.translation = Some(TranslationJson {
            offset_px: offset_m * 100.0,
            direction: Direction::of(offset_m, 0.05),
            target: PointJson { x: 320.0, y: 200.0 },
            offset_m: Some(offset_m),
        });
    }
    if plate {
        l.labels = vec![
            LabelJson {
                bbox: [100, 100, 80, 30],
                text: Some("HV-07".into()),
                text_confidence: Some(0.9),
            },
            LabelJson {
                bbox: [300, 100, 80, 30],
                text: Some("PV 01".into()),
                text_confidence: Some(0.8),
            },
        ];
    }
    l
}

fn main() -> anyhow::Result<()> {
    let dir = std::env::args_os()
        .nth(1)
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| std::env::temp_dir().join("rovvision-subtitle-demo"));
    std::fs::create_dir_all(&dir)?;
    let fps = 12.0;
    let mut w = SubtitleWriter::create(&dir)?;
    for k in 0..48u64 {
        let l = match k {
            0..=7 => line(k, fps, 0.0, 0.0, Suggestion::Search, false),
            8..=23 => line(
                k,
                fps,
                -16.0 + k as f64 * 0.5,
                0.42,
                Suggestion::RotateLeft,
                true,
            ),
            24..=35 => line(
                k,
                fps,
                0.2,
                0.42 - (k - 24) as f64 * 0.02,
                Suggestion::MoveRight,
                true,
            ),
            _ => line(k, fps, 0.1, 0.01, Suggestion::Hold, false),
        };
        w.push(&l)?;
    }
    let cues = w.finish(48.0 * 1000.0 / fps)?;
    println!("{cues} cues in {}", dir.display());
    Ok(())
}
