//! Latency histograms (docs/ARCHITECTURE.md §3): hdrhistogram in ns, 3 significant digits, written as the
//! classic `.hgrm` percentile distribution and as V2 interval logs, so standard HdrHistogram tools
//! (HistogramLogAnalyzer, the online plotter) read them.
//!
//! Recording never allocates: the histogram is created with its full range up front and
//! `saturating_record` clamps out-of-range values into it.

use hdrhistogram::Histogram;
use hdrhistogram::serialization::V2DeflateSerializer;
use hdrhistogram::serialization::interval_log::IntervalLogWriterBuilder;
use std::io::Write;

/// Highest recordable latency, ns (10 s).
pub const MAX_NS: u64 = 10_000_000_000;

/// A latency histogram with its per-interval history (one histogram per `interval_ticks`
/// samples, preallocated for `intervals` intervals).
#[derive(Debug, Clone)]
pub struct LatencyRecorder {
    total: Histogram<u64>,
    intervals: Vec<Histogram<u64>>,
    current: usize,
    in_interval: u64,
    interval_len: u64,
}

fn new_hist() -> Histogram<u64> {
    Histogram::new_with_bounds(1, MAX_NS, 3).expect("static histogram bounds are valid")
}

impl LatencyRecorder {
    /// A recorder whose interval log holds `intervals` intervals of `interval_len` samples.
    pub fn new(intervals: usize, interval_len: u64) -> Self {
        Self {
            total: new_hist(),
            intervals: (0..intervals.max(1)).map(|_| new_hist()).collect(),
            current: 0,
            in_interval: 0,
            interval_len: interval_len.max(1),
        }
    }

    /// Record one latency, ns. Never allocates.
    pub fn record(&mut self, ns: u64) {
        self.total.saturating_record(ns.max(1));
        if let Some(h) = self.intervals.get_mut(self.current) {
            h.saturating_record(ns.max(1));
        }
        self.in_interval += 1;
        if self.in_interval >= self.interval_len && self.current + 1 < self.intervals.len() {
            self.current += 1;
            self.in_interval = 0;
        }
    }

    /// The whole-run histogram.
    pub fn histogram(&self) -> &Histogram<u64> {
        &self.total
    }

    /// p50, p99, p99.9, max and count.
    pub fn summary(&self) -> (u64, u64, u64, u64, u64) {
        let h = &self.total;
        (
            h.value_at_quantile(0.5),
            h.value_at_quantile(0.99),
            h.value_at_quantile(0.999),
            h.max(),
            h.len(),
        )
    }

    /// Write the `.hgrm` percentile distribution (values in µs, as HdrHistogram's tools expect
    /// with an output scaling ratio of 1000).
    pub fn write_hgrm(&self, mut w: impl Write) -> std::io::Result<()> {
        write_percentiles(&self.total, &mut w)
    }

    /// Write the V2 (deflate) interval log, one histogram per interval of `interval_s` seconds.
    pub fn write_interval_log(
        &self,
        w: impl Write,
        interval_s: f64,
        tag: &str,
    ) -> std::io::Result<()> {
        let mut ser = V2DeflateSerializer::new();
        let mut w = w;
        let mut log = IntervalLogWriterBuilder::new()
            .add_comment(&format!("quadfdi latency: {tag}, ns"))
            .with_max_value_divisor(1000.0)
            .begin_log_with(&mut w, &mut ser)
            .map_err(std::io::Error::other)?;
        let last = if self.in_interval == 0 {
            self.current
        } else {
            self.current + 1
        };
        for (i, h) in self.intervals.iter().take(last).enumerate() {
            log.write_histogram(
                h,
                std::time::Duration::from_secs_f64(i as f64 * interval_s),
                std::time::Duration::from_secs_f64(interval_s),
                hdrhistogram::serialization::interval_log::Tag::new(tag),
            )
            .map_err(std::io::Error::other)?;
        }
        Ok(())
    }
}

/// HdrHistogram's `outputPercentileDistribution` format, values scaled ns → µs.
pub fn write_percentiles(h: &Histogram<u64>, w: &mut impl Write) -> std::io::Result<()> {
    writeln!(
        w,
        "{:>12} {:>14} {:>10} {:>14}\n",
        "Value", "Percentile", "TotalCount", "1/(1-Percentile)"
    )?;
    // TotalCount is cumulative, as HdrHistogram's own output (and its plotters) have it.
    let mut total = 0u64;
    for v in h.iter_quantiles(5) {
        total += v.count_since_last_iteration();
        let q = v.quantile_iterated_to();
        let value = v.value_iterated_to() as f64 / 1000.0;
        if q < 1.0 {
            writeln!(
                w,
                "{value:>12.3} {q:>14.12} {total:>10} {:>14.2}",
                1.0 / (1.0 - q)
            )?;
        } else {
            writeln!(w, "{value:>12.3} {q:>14.12} {total:>10}")?;
        }
    }
    writeln!(
        w,
        "#[Mean    = {:>12.3}, StdDeviation   = {:>12.3}]",
        h.mean() / 1000.0,
        h.stdev() / 1000.0
    )?;
    writeln!(
        w,
        "#[Max     = {:>12.3}, Total count    = {:>12}]",
        h.max() as f64 / 1000.0,
        h.len()
    )?;
    writeln!(
        w,
        "#[Buckets = {:>12}, SubBuckets     = {:>12}]",
        h.buckets(),
        h.distinct_values()
    )?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn records_summarises_and_writes_both_formats() {
        let mut r = LatencyRecorder::new(3, 100);
        for i in 0..250u64 {
            r.record(1000 + i * 10);
        }
        let (p50, p99, _, max, n) = r.summary();
        assert_eq!(n, 250);
        assert!((2200..=2300).contains(&p50), "{p50}");
        assert!(p99 <= max && max >= 3490);
        let mut hgrm = Vec::new();
        r.write_hgrm(&mut hgrm).unwrap();
        let text = String::from_utf8(hgrm).unwrap();
        assert!(text.contains("Percentile") && text.contains("#[Max"));
        // HdrHistogram's layout: TotalCount cumulative, ending at the number of samples on the
        // 100th percentile line; values in µs.
        let rows: Vec<Vec<&str>> = text
            .lines()
            .skip(2)
            .take_while(|l| !l.starts_with('#'))
            .map(|l| l.split_whitespace().collect())
            .collect();
        let counts: Vec<u64> = rows.iter().map(|r| r[2].parse().unwrap()).collect();
        assert!(counts.windows(2).all(|w| w[0] <= w[1]), "{text}");
        let last = rows.last().unwrap();
        assert_eq!((last[1], last[2]), ("1.000000000000", "250"), "{text}");
        assert!((3.48..=3.5).contains(&last[0].parse::<f64>().unwrap()));
        let mut log = Vec::new();
        r.write_interval_log(&mut log, 0.1, "detection_loop")
            .unwrap();
        let log = String::from_utf8(log).unwrap();
        assert_eq!(
            log.lines()
                .filter(|l| l.starts_with("Tag=detection_loop"))
                .count(),
            3,
            "{log}"
        );
    }
}
