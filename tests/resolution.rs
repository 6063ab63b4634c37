//! The same scene at 720p and 1080p gives the same answer: the thesis's
//! pixel sizes are scaled with the frame height.

use rovvision::params::Params;
use rovvision::pipeline::{FrameAnalysis, Pipeline};
use rovvision::scene::{render, SceneSpec};

fn analyse(height: u32, psi: f64, lateral: f64) -> FrameAnalysis {
    let spec = SceneSpec {
        width: height * 16 / 9,
        height,
        psi_deg: psi,
        lateral_m: lateral,
        seed: 7,
        ..SceneSpec::default()
    };
    let (img, _) = render(&spec).unwrap();
    Pipeline::new(Params::default()).analyze(&img).unwrap()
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
    let mut p = Params::default();
    p.scale_with_frame = false;
    let fp = p.for_frame(1920, 1080);
    assert_eq!(
        (
            fp.blur,
            fp.label_blur,
            fp.mask_dilate,
            fp.border,
            fp.hough_votes
        ),
        (15, 47, 80, 10, 60)
    );
}
