//! The same scene at 720p and 1080p gives the same answer: the thesis's
//! pixel sizes are scaled with the frame height.

use rovvision::params::Params;
use rovvision::pipeline::{FrameAnalysis, Pipeline};
use rovvision::scene::{render, SceneSpec};

fn analyse(height: u32, psi: f64, lateral: f64) -> FrameAnalysis {
    analyse_at(height, psi, lateral, 0)
}

/// `analysis_height` 0 analyses at the native resolution.
fn analyse_at(height: u32, psi: f64, lateral: f64, analysis_height: u32) -> FrameAnalysis {
    let spec = SceneSpec {
        width: height * 16 / 9,
        height,
        psi_deg: psi,
        lateral_m: lateral,
        seed: 7,
        ..SceneSpec::default()
    };
    let (img, _) = render(&spec).unwrap();
    let mut params = Params::default();
    params.frame.analysis_height = analysis_height;
    Pipeline::new(params).analyze(&img).unwrap()
}

fn label_iou(
    a: &rovvision::stages::labels::LabelBox,
    b: &rovvision::stages::labels::LabelBox,
) -> f64 {
    let ix = (a.x + a.w).min(b.x + b.w) - a.x.max(b.x);
    let iy = (a.y + a.h).min(b.y + b.h) - a.y.max(b.y);
    if ix <= 0 || iy <= 0 {
        return 0.0;
    }
    let inter = (ix * iy) as f64;
    inter / ((a.w * a.h + b.w * b.h) as f64 - inter)
}

fn tf_dir(a: &FrameAnalysis) -> Option<rovvision::stages::rotation::Direction> {
    a.translation.as_ref().map(|t| t.direction)
}

#[test]
fn downscaled_analysis_answers_in_full_resolution_pixels() {
    for (psi, lateral) in [(9.0, 0.0), (-3.5, 0.3), (0.3, -0.5)] {
        let full = analyse_at(1080, psi, lateral, 0);
        let small = analyse_at(1080, psi, lateral, 360);

        assert_eq!((small.width, small.height), (1920, 1080));
        assert!((small.camera.f - full.camera.f).abs() < 1e-9);
        assert_eq!(
            small.suggestion, full.suggestion,
            "psi {psi} lateral {lateral}"
        );
        assert_eq!(tf_dir(&small), tf_dir(&full), "sway direction");
        let (rf, rs) = (full.rotation.unwrap(), small.rotation.unwrap());
        assert!(
            (rf.psi_deg - rs.psi_deg).abs() < 0.5,
            "{} vs {}",
            rf.psi_deg,
            rs.psi_deg
        );
        // Each end of the reference edge is where the full-resolution
        // analysis saw structure, in the same pixels: on one of its lines
        // or at the end of one (a corner). The two edges of a beam are
        // equally good references, so either may be chosen.
        let ss = rs.reference.segment;
        let dist = |a: rovvision::geometry::Point, b: rovvision::geometry::Point| {
            (a.x - b.x).hypot(a.y - b.y)
        };
        for end in [ss.start, ss.end] {
            let seen = full.lines.iter().any(|l| {
                l.line().signed_distance(end).abs() < 6.0
                    || dist(end, l.segment.start) < 8.0
                    || dist(end, l.segment.end) < 8.0
            });
            assert!(seen, "{end:?} of {ss:?} is not on {:?}", full.lines);
        }
        let (tf, ts) = (full.translation.unwrap(), small.translation.unwrap());
        assert!(
            // 2% of the width, as between 720p and 1080p above.
            (tf.offset_px - ts.offset_px).abs() < 0.02 * 1920.0,
            "{} vs {}",
            tf.offset_px,
            ts.offset_px
        );
        assert_eq!(
            full.labels.len(),
            small.labels.len(),
            "{:?} vs {:?}",
            full.labels,
            small.labels
        );
        for (a, b) in full.labels.iter().zip(&small.labels) {
            assert!(label_iou(a, b) > 0.7, "{a:?} vs {b:?}");
        }
    }
}

#[test]
fn same_scene_same_answer_at_720p_and_1080p() {
    for (psi, lateral) in [(7.0, 0.0), (-4.0, 0.2), (0.2, -0.4)] {
        let a = analyse(720, psi, lateral);
        let b = analyse(1080, psi, lateral);
        assert_eq!(a.suggestion, b.suggestion, "psi {psi} lateral {lateral}");
        let (ra, rb) = (a.rotation.unwrap(), b.rotation.unwrap());
        assert!(
            (ra.psi_deg - rb.psi_deg).abs() < 0.3,
            "{} vs {}",
            ra.psi_deg,
            rb.psi_deg
        );
        assert!(
            (ra.psi_deg - psi).abs() < 0.5,
            "720p psi {} truth {psi}",
            ra.psi_deg
        );
        // Offsets in pixels scale with the frame.
        let (ta, tb) = (a.translation.unwrap(), b.translation.unwrap());
        assert!(
            (ta.offset_px * 1.5 - tb.offset_px).abs() < 0.02 * 1920.0,
            "{} vs {}",
            ta.offset_px,
            tb.offset_px
        );
        assert_eq!(
            a.labels.len(),
            b.labels.len(),
            "labels {:?} vs {:?}",
            a.labels,
            b.labels
        );
        for (la, lb) in a.labels.iter().zip(&b.labels) {
            let ca = (la.x as f64 + la.w as f64 / 2.0) * 1.5;
            let cb = lb.x as f64 + lb.w as f64 / 2.0;
            assert!((ca - cb).abs() < 15.0, "{la:?} vs {lb:?}");
        }
        assert_eq!(
            a.by_class().iter().sum::<usize>() > 0,
            b.by_class().iter().sum::<usize>() > 0
        );
    }
}

#[test]
fn unscaled_sizes_are_available_for_thesis_comparison() {
    let p = Params {
        frame: rovvision::params::FrameSizeParams {
            no_scale: true,
            ..Default::default()
        },
        ..Default::default()
    };
    let fp = p.for_frame(1920, 1080);
    assert_eq!(
        (
            fp.edges.blur,
            fp.labels.blur,
            fp.mask.dilate,
            fp.mask.border,
            fp.lines.hough_votes
        ),
        (15, 47, 80, 10, 60)
    );
}
