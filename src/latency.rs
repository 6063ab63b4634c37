//! Latency from a frame's arrival to its guidance line, as a histogram:
//! fixed memory however long a live run lasts.

use serde::Serialize;
use std::time::Duration;

/// Width of a bin, milliseconds.
const BIN_MS: f64 = 0.5;
/// Bins up to this many milliseconds; longer latencies fall in the last.
const RANGE_MS: f64 = 20_000.0;

/// Counts of latencies in 0.5 ms bins (80 KB), with the exact largest.
pub struct LatencyHistogram {
    bins: Vec<u32>,
    count: u64,
    max_ms: f64,
}

/// What a run's latencies add up to, milliseconds.
#[derive(Serialize, Debug, Clone, Copy, PartialEq)]
pub struct LatencySummary {
    pub frames: u64,
    pub median_ms: f64,
    pub p95_ms: f64,
    pub max_ms: f64,
}

impl Default for LatencyHistogram {
    fn default() -> Self {
        LatencyHistogram {
            bins: vec![0; (RANGE_MS / BIN_MS) as usize + 1],
            count: 0,
            max_ms: 0.0,
        }
    }
}

impl LatencyHistogram {
    pub fn push(&mut self, latency: Duration) {
        let ms = latency.as_secs_f64() * 1000.0;
        let bin = ((ms / BIN_MS) as usize).min(self.bins.len() - 1);
        self.bins[bin] = self.bins[bin].saturating_add(1);
        self.count += 1;
        self.max_ms = self.max_ms.max(ms);
    }

    /// The latency below which a share `q` (0..=1) of the frames fall:
    /// the middle of its bin, at most the largest seen.
    pub fn quantile(&self, q: f64) -> Option<f64> {
        if self.count == 0 {
            return None;
        }
        let rank = ((q.clamp(0.0, 1.0) * self.count as f64).ceil() as u64).max(1);
        let mut seen = 0u64;
        let last = self.bins.len() - 1;
        for (i, n) in self.bins.iter().enumerate() {
            seen += *n as u64;
            if seen >= rank {
                // The last bin holds everything beyond the range: its
                // middle would understate them.
                return Some(if i == last {
                    self.max_ms
                } else {
                    ((i as f64 + 0.5) * BIN_MS).min(self.max_ms)
                });
            }
        }
        Some(self.max_ms)
    }

    pub fn summary(&self) -> Option<LatencySummary> {
        let round = |v: f64| (v * 10.0).round() / 10.0;
        Some(LatencySummary {
            frames: self.count,
            median_ms: round(self.quantile(0.5)?),
            p95_ms: round(self.quantile(0.95)?),
            max_ms: round(self.max_ms),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_come_from_the_bins_within_half_a_millisecond() {
        let mut h = LatencyHistogram::default();
        assert!(h.summary().is_none());
        for ms in 1..=100u64 {
            h.push(Duration::from_millis(ms));
        }
        let s = h.summary().unwrap();
        assert_eq!(s.frames, 100);
        assert!((s.median_ms - 50.0).abs() <= 0.5, "{s:?}");
        assert!((s.p95_ms - 95.0).abs() <= 0.5, "{s:?}");
        assert_eq!(s.max_ms, 100.0);
    }

    #[test]
    fn a_latency_beyond_the_range_counts_in_the_last_bin_and_the_maximum() {
        let mut h = LatencyHistogram::default();
        h.push(Duration::from_millis(3));
        h.push(Duration::from_secs(60));
        assert_eq!(h.summary().unwrap().max_ms, 60_000.0);
        assert_eq!(h.quantile(1.0), Some(60_000.0));
        assert!((h.quantile(0.5).unwrap() - 3.25).abs() < 1e-9);
    }
}
