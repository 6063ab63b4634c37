//! Reference-edge tracking across video frames (departure from the thesis,
//! which judges every frame alone).
//!
//! The single-frame rule picks the reference among a frame's candidate
//! edges; in one frame out of many, clutter, a label edge or a half-lit
//! beam wins, and the suggestion flips for that frame. Along a video the
//! vehicle's heading changes smoothly, so a frame whose reference jumps
//! away from a steady track, while one of its own candidates continues the
//! track, takes that candidate. Nothing is invented: a frame without such a
//! candidate keeps its own estimate (and a lasting change, such as the
//! vehicle rounding a corner to another side, becomes the new track after
//! two frames); a frame without structure stays "search".

use crate::pipeline::{FrameAnalysis, Pipeline};
use std::collections::VecDeque;

/// A reference this far (degrees of psi) from the track's prediction is
/// a jump, not motion.
pub const JUMP_DEG: f64 = 8.0;
/// A candidate this close to the prediction continues the track.
pub const MATCH_DEG: f64 = 4.0;
/// A jump within this of 90 deg is a change of side, not an outlier.
pub const SIDE_SWITCH_DEG: f64 = 20.0;
/// Estimates older than this (ms) no longer predict.
pub const MEMORY_MS: f64 = 1000.0;

#[derive(Debug, Default)]
pub struct ReferenceTracker {
    /// (pts_ms, psi_deg) of the latest frames with a reference, oldest first.
    track: VecDeque<(f64, f64)>,
    /// Frames whose reference was taken from the track.
    pub switched: u64,
}

impl ReferenceTracker {
    pub fn new() -> Self {
        Self::default()
    }

    /// The psi expected at `pts_ms`: the last two estimates extrapolated,
    /// when they agree with each other and are recent.
    pub fn predict(&self, pts_ms: f64) -> Option<f64> {
        let n = self.track.len();
        if n < 2 {
            return None;
        }
        let (t1, a) = self.track[n - 2];
        let (t2, b) = self.track[n - 1];
        if pts_ms - t1 > MEMORY_MS || (b - a).abs() > JUMP_DEG {
            return None;
        }
        let slope = if t2 > t1 { (b - a) / (t2 - t1) } else { 0.0 };
        let step = (slope * (pts_ms - t2)).clamp(-JUMP_DEG, JUMP_DEG);
        Some(b + step)
    }

    /// Applies the track to one frame's analysis (frames in order) and
    /// records its reference. Returns whether the reference was changed.
    pub fn apply(&mut self, pipeline: &Pipeline, pts_ms: f64, a: &mut FrameAnalysis) -> bool {
        let mut switched = false;
        if let (Some(predicted), Some(r)) = (self.predict(pts_ms), a.rotation.as_ref()) {
            let jump = (r.psi_deg - predicted).abs();
            // About a right angle is the other side of the module coming
            // round a corner into view: the single-frame rule's choice of
            // the more frontal side stands.
            let other_side = (jump - 90.0).abs() <= SIDE_SWITCH_DEG;
            if jump > JUMP_DEG && !other_side {
                let camera = a.camera;
                let best = a
                    .candidates
                    .iter()
                    .filter(|c| (camera.psi_deg(c.line()) - predicted).abs() <= MATCH_DEG)
                    .max_by(|x, y| x.segment.length().total_cmp(&y.segment.length()))
                    .copied();
                if let Some(c) = best {
                    pipeline.guide_with_reference(a, c);
                    switched = true;
                    self.switched += 1;
                }
            }
        }
        if let Some(r) = &a.rotation {
            self.track.push_back((pts_ms, r.psi_deg));
            while self.track.len() > 2 {
                self.track.pop_front();
            }
        }
        switched
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tracker(points: &[(f64, f64)]) -> ReferenceTracker {
        ReferenceTracker {
            track: points.iter().copied().collect(),
            switched: 0,
        }
    }

    #[test]
    fn predicts_by_extrapolating_a_steady_track() {
        let t = tracker(&[(0.0, 10.0), (100.0, 12.0)]);
        assert!((t.predict(200.0).unwrap() - 14.0).abs() < 1e-9);
        // The step is capped: a long gap does not run away.
        assert!((t.predict(900.0).unwrap() - 20.0).abs() < 1e-9);
    }

    /// A rendered frame at `psi` through the pipeline.
    fn analysed(psi: f64) -> (Pipeline, FrameAnalysis) {
        let spec = crate::scene::SceneSpec {
            width: 640,
            height: 360,
            psi_deg: psi,
            seed: 3,
            ..crate::scene::SceneSpec::default()
        };
        let (img, _) = crate::scene::render(&spec).unwrap();
        let pipeline = Pipeline::new(crate::params::Params::default());
        let a = pipeline.analyze(&img).unwrap();
        (pipeline, a)
    }

    #[test]
    fn a_jump_away_from_the_track_takes_the_candidate_that_continues_it() {
        let (pipeline, a) = analysed(6.0);
        let true_psi = a.rotation.unwrap().psi_deg;
        assert!((true_psi - 6.0).abs() < 1.0, "{true_psi}");
        // A frame whose single-frame rule picked a wrong line: the same
        // analysis with its reference rotated by 20 deg.
        let mut wrong = a.clone();
        let mut r = wrong.rotation.unwrap();
        r.psi_deg += 20.0;
        wrong.rotation = Some(r);
        let mut t = tracker(&[(0.0, true_psi), (100.0, true_psi)]);
        assert!(t.apply(&pipeline, 200.0, &mut wrong));
        assert!(wrong.reference_from_track);
        let fixed = wrong.rotation.unwrap().psi_deg;
        assert!((fixed - true_psi).abs() < 1e-9, "{fixed} vs {true_psi}");
        assert_eq!(wrong.suggestion, a.suggestion);
        assert_eq!(t.switched, 1);

        // About a right angle away is another side: left as it is.
        let mut other = a.clone();
        let mut r = other.rotation.unwrap();
        r.psi_deg -= 88.0;
        other.rotation = Some(r);
        let mut t = tracker(&[(0.0, true_psi), (100.0, true_psi)]);
        assert!(!t.apply(&pipeline, 200.0, &mut other));
        assert!(!other.reference_from_track);
        assert!((other.rotation.unwrap().psi_deg - (true_psi - 88.0)).abs() < 1e-9);

        // No candidate near the track: the frame keeps its own estimate,
        // and two such frames make the new track.
        let mut lone = a.clone();
        lone.candidates.clear();
        let mut r = lone.rotation.unwrap();
        r.psi_deg += 20.0;
        lone.rotation = Some(r);
        let mut t = tracker(&[(0.0, true_psi), (100.0, true_psi)]);
        assert!(!t.apply(&pipeline, 200.0, &mut lone.clone()));
        assert!(!t.apply(&pipeline, 300.0, &mut lone.clone()));
        assert!((t.predict(400.0).unwrap() - (true_psi + 20.0)).abs() < 1e-9);
    }

    #[test]
    fn no_prediction_from_a_jump_a_stale_track_or_one_point() {
        assert!(tracker(&[(0.0, 10.0), (100.0, 30.0)])
            .predict(200.0)
            .is_none());
        assert!(tracker(&[(0.0, 10.0), (100.0, 11.0)])
            .predict(1500.0)
            .is_none());
        assert!(tracker(&[(0.0, 10.0)]).predict(100.0).is_none());
        assert!(tracker(&[]).predict(100.0).is_none());
    }
}
