//! Duplicate-line merging (thesis section 3.1.3, docs/format.md section 3).
//!
//! Two lines are duplicates when their normals differ by at most
//! `theta_tol` and their `rho` by at most `rho_tol`, or when their normals
//! are nearly opposite (the same line seen from the other side of the
//! origin), which in normalised form means `rho_a + rho_b <= rho_tol`.
//! Angles are compared modulo 2 pi, so a pair straddling theta = 0 merges
//! (the thesis listing never merges it).

pub use super::hough::VotedLine;
use crate::geometry::Line;
use std::f64::consts::{PI, TAU};

/// A merged group: the vote-weighted mean of its members.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MergedLine {
    pub line: Line,
    /// The group's strongest member: a line that lies on one real edge,
    /// where the mean of two close parallel edges (both sides of a beam)
    /// may lie on neither.
    pub seed: Line,
    pub votes: f64,
    pub members: usize,
}

#[derive(Clone, Copy, Debug)]
pub struct MergeTolerance {
    pub theta_rad: f64,
    pub rho_px: f64,
}

/// `other` expressed in `seed`'s parameterisation, if the two are duplicates.
fn aligned(seed: &Line, other: &Line, tol: &MergeTolerance) -> Option<(f64, f64)> {
    let mut d = (other.theta - seed.theta).rem_euclid(TAU);
    if d > PI {
        d -= TAU;
    }
    if d.abs() <= tol.theta_rad {
        let (rho, theta) = (other.rho, seed.theta + d);
        return ((rho - seed.rho).abs() <= tol.rho_px).then_some((rho, theta));
    }
    let opposite = if d > 0.0 { d - PI } else { d + PI };
    if opposite.abs() <= tol.theta_rad {
        let (rho, theta) = (-other.rho, seed.theta + opposite);
        return ((rho - seed.rho).abs() <= tol.rho_px).then_some((rho, theta));
    }
    None
}

/// Merges duplicates. `lines` should come strongest first (as OpenCV's
/// Hough returns them): each line joins the first group whose strongest
/// member it duplicates, so groups cannot drift by chaining.
pub fn merge_duplicates(lines: &[VotedLine], tol: MergeTolerance) -> Vec<MergedLine> {
    struct Group {
        seed: Line,
        weight: f64,
        sum_rho: f64,
        sum_theta: f64,
        members: usize,
    }
    let mut groups: Vec<Group> = Vec::new();
    for vl in lines {
        let w = vl.votes.max(1.0);
        let joined = groups
            .iter_mut()
            .find_map(|g| aligned(&g.seed, &vl.line, &tol).map(|(rho, theta)| (g, rho, theta)));
        match joined {
            Some((g, rho, theta)) => {
                g.weight += w;
                g.sum_rho += w * rho;
                g.sum_theta += w * theta;
                g.members += 1;
            }
            None => groups.push(Group {
                seed: vl.line,
                weight: w,
                sum_rho: w * vl.line.rho,
                sum_theta: w * vl.line.theta,
                members: 1,
            }),
        }
    }
    groups
        .into_iter()
        .map(|g| MergedLine {
            line: Line::new(g.sum_rho / g.weight, g.sum_theta / g.weight),
            seed: g.seed,
            votes: g.weight,
            members: g.members,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    const TOL: MergeTolerance = MergeTolerance {
        theta_rad: 0.25,
        rho_px: 40.0,
    };

    fn vl(rho: f64, theta: f64, votes: f64) -> VotedLine {
        VotedLine {
            line: Line::new(rho, theta),
            votes,
        }
    }

    #[test]
    fn known_duplicates_merge_to_weighted_mean() {
        let merged = merge_duplicates(&[vl(200.0, 1.50, 300.0), vl(210.0, 1.52, 100.0)], TOL);
        assert_eq!(merged.len(), 1);
        assert_eq!(merged[0].members, 2);
        assert!((merged[0].line.rho - 202.5).abs() < 1e-9);
        assert!((merged[0].line.theta - 1.505).abs() < 1e-9);
    }

    #[test]
    fn distinct_lines_stay_apart() {
        let merged = merge_duplicates(
            &[
                vl(200.0, 1.50, 300.0),
                vl(300.0, 1.50, 200.0),
                vl(200.0, 0.9, 100.0),
            ],
            TOL,
        );
        assert_eq!(merged.len(), 3);
    }

    #[test]
    fn pair_straddling_theta_zero_merges_into_a_vertical_line() {
        // x cos(0.02) ... and its twin just below theta = 0 (2 pi - 0.02).
        let merged = merge_duplicates(&[vl(320.0, 0.02, 100.0), vl(318.0, TAU - 0.02, 100.0)], TOL);
        assert_eq!(merged.len(), 1);
        let l = merged[0].line;
        assert!(
            l.theta < 1e-9 || (TAU - l.theta) < 1e-9,
            "theta {}",
            l.theta
        );
        assert!((l.rho - 319.0).abs() < 1e-9);
    }

    #[test]
    fn opposite_normals_near_origin_merge() {
        // OpenCV gives (rho = -3, theta = 3.1) for a line that, normalised,
        // is (3, 3.1 - pi + 2 pi); its twin (2, 0.03) is the same line.
        let a = vl(2.0, 0.03, 100.0);
        let b = VotedLine {
            line: Line::new(-3.0, 3.1),
            votes: 100.0,
        };
        assert_eq!(merge_duplicates(&[a, b], TOL).len(), 1);
        // Opposite normals far from the origin are different lines.
        let c = vl(100.0, 0.03, 100.0);
        let d = vl(100.0, 0.03 + PI, 100.0);
        assert_eq!(merge_duplicates(&[c, d], TOL).len(), 2);
    }

    #[test]
    fn weaker_line_cannot_chain_groups() {
        // 0.2 rad steps: each close to its neighbour, the ends 0.4 apart.
        let merged = merge_duplicates(
            &[
                vl(200.0, 1.0, 300.0),
                vl(200.0, 1.2, 200.0),
                vl(200.0, 1.4, 100.0),
            ],
            TOL,
        );
        assert_eq!(merged.len(), 2);
    }
}
