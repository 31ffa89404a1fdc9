//! Per-node timing statistics of a run: calls, mean / p50 / p95 / max processing time and time
//! spent waiting. Memory stays constant however long the run (a log-scale histogram).

use serde::Serialize;
use std::time::Duration;

/// Relative width of a histogram bucket: percentiles are exact to about 2 %.
const BUCKET_RATIO: f64 = 1.02;
/// Buckets up to 1.02^1400 ns ≈ 10^12 ns; longer calls land in the last one.
const BUCKETS: usize = 1400;

/// Accumulates durations of one node's calls.
#[derive(Clone, Debug)]
pub struct DurationHistogram {
    counts: Vec<u64>,
    calls: u64,
    total_ns: u128,
    max_ns: u64,
}

impl Default for DurationHistogram {
    fn default() -> Self {
        DurationHistogram {
            counts: vec![0; BUCKETS],
            calls: 0,
            total_ns: 0,
            max_ns: 0,
        }
    }
}

impl DurationHistogram {
    /// Records one duration.
    pub fn record(&mut self, d: Duration) {
        let ns = u64::try_from(d.as_nanos()).unwrap_or(u64::MAX);
        let bucket = if ns <= 1 {
            0
        } else {
            ((ns as f64).ln() / BUCKET_RATIO.ln()) as usize
        };
        self.counts[bucket.min(BUCKETS - 1)] += 1;
        self.calls += 1;
        self.total_ns += u128::from(ns);
        self.max_ns = self.max_ns.max(ns);
    }

    /// Number of recorded durations.
    pub fn calls(&self) -> u64 {
        self.calls
    }

    /// Mean duration in milliseconds (0 without calls).
    pub fn mean_ms(&self) -> f64 {
        if self.calls == 0 {
            0.0
        } else {
            self.total_ns as f64 / self.calls as f64 / 1e6
        }
    }

    /// Total of all durations in milliseconds.
    pub fn total_ms(&self) -> f64 {
        self.total_ns as f64 / 1e6
    }

    /// Largest duration in milliseconds.
    pub fn max_ms(&self) -> f64 {
        self.max_ns as f64 / 1e6
    }

    /// The `q`-quantile (0..=1) in milliseconds, to the histogram's resolution, never above max.
    pub fn quantile_ms(&self, q: f64) -> f64 {
        if self.calls == 0 {
            return 0.0;
        }
        let rank = ((q.clamp(0.0, 1.0) * self.calls as f64).ceil() as u64).max(1);
        let mut seen = 0;
        for (b, &c) in self.counts.iter().enumerate() {
            seen += c;
            if seen >= rank {
                // Geometric centre of the bucket.
                let ns = BUCKET_RATIO.powf(b as f64 + 0.5);
                return (ns / 1e6).min(self.max_ms());
            }
        }
        self.max_ms()
    }
}

/// Statistics of one node after a run.
#[derive(Clone, Debug, Serialize)]
pub struct NodeStats {
    /// Node id.
    pub node: String,
    /// Node kind.
    pub kind: String,
    /// Completed `process` calls.
    pub calls: u64,
    /// Mean time per call (ms).
    pub mean_ms: f64,
    /// Median time per call (ms).
    pub p50_ms: f64,
    /// 95th percentile time per call (ms).
    pub p95_ms: f64,
    /// Longest call (ms).
    pub max_ms: f64,
    /// Total processing time (ms).
    pub total_ms: f64,
    /// Total time between calls: waiting for inputs, for room downstream or for a worker (ms).
    pub wait_ms: f64,
    /// Inputs the node got past with a warning ([`crate::Node::warnings`]).
    pub warnings: u64,
}

impl NodeStats {
    /// Summarises a histogram.
    pub fn from_histogram(node: &str, kind: &str, h: &DurationHistogram, wait: Duration) -> Self {
        NodeStats {
            node: node.to_string(),
            kind: kind.to_string(),
            calls: h.calls(),
            mean_ms: h.mean_ms(),
            p50_ms: h.quantile_ms(0.5),
            p95_ms: h.quantile_ms(0.95),
            max_ms: h.max_ms(),
            total_ms: h.total_ms(),
            wait_ms: wait.as_secs_f64() * 1e3,
            warnings: 0,
        }
    }
}

/// Statistics of a whole run.
#[derive(Clone, Debug, Default, Serialize)]
pub struct RunStats {
    /// Frames that reached every sink.
    pub frames: u64,
    /// Wall-clock time of the run (s).
    pub wall_s: f64,
    /// Frames per second over the run.
    pub fps: f64,
    /// Worker threads used.
    pub threads: usize,
    /// Per node, in graph order.
    pub nodes: Vec<NodeStats>,
}

impl RunStats {
    /// The statistics as an aligned text table.
    pub fn table(&self) -> String {
        let w = self.nodes.iter().map(|n| n.node.len()).max().unwrap_or(4).max(4);
        let mut s = format!(
            "{:<w$}  {:>7}  {:>9}  {:>9}  {:>9}  {:>9}  {:>10}\n",
            "node", "calls", "mean ms", "p50 ms", "p95 ms", "max ms", "wait ms"
        );
        for n in &self.nodes {
            s += &format!(
                "{:<w$}  {:>7}  {:>9.3}  {:>9.3}  {:>9.3}  {:>9.3}  {:>10.1}\n",
                n.node, n.calls, n.mean_ms, n.p50_ms, n.p95_ms, n.max_ms, n.wait_ms
            );
        }
        let warned: Vec<String> = self
            .nodes
            .iter()
            .filter(|n| n.warnings > 0)
            .map(|n| format!("{} {}", n.node, n.warnings))
            .collect();
        if !warned.is_empty() {
            s += &format!(
                "warnings: {} (the nodes' summaries say what)\n",
                warned.join(", ")
            );
        }
        s += &format!(
            "{} frames in {:.2} s ({:.1} frames/s) on {} thread{}",
            self.frames,
            self.wall_s,
            self.fps,
            self.threads,
            if self.threads == 1 { "" } else { "s" }
        );
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_are_close() {
        let mut h = DurationHistogram::default();
        for i in 1..=1000u64 {
            h.record(Duration::from_micros(i));
        }
        assert_eq!(h.calls(), 1000);
        assert!((h.quantile_ms(0.5) - 0.5).abs() < 0.02, "{}", h.quantile_ms(0.5));
        assert!((h.quantile_ms(0.95) - 0.95).abs() < 0.03);
        assert!((h.max_ms() - 1.0).abs() < 1e-9);
        assert!((h.mean_ms() - 0.5005).abs() < 1e-6);
    }
}
