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

/// A latency histogram of the whole run, and — when given a file — its V2 interval log (one
/// histogram per `interval_len` samples), written as each interval completes: memory does not
/// grow with the length of the run.
#[derive(Debug)]
pub struct LatencyRecorder {
    total: Histogram<u64>,
    current: Histogram<u64>,
    in_interval: u64,
    interval_len: u64,
    log: Option<IntervalLog>,
}

fn new_hist() -> Histogram<u64> {
    Histogram::new_with_bounds(1, MAX_NS, 3).expect("static histogram bounds are valid")
}

/// A V2 (deflate) interval log being written.
struct IntervalLog {
    out: std::io::BufWriter<std::fs::File>,
    tag: String,
    interval_s: f64,
    written: u64,
    error: Option<std::io::Error>,
}

impl std::fmt::Debug for IntervalLog {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("IntervalLog")
            .field("tag", &self.tag)
            .finish()
    }
}

impl IntervalLog {
    /// Append `h` as the next interval (the log's header with the first).
    fn write(&mut self, h: &Histogram<u64>) {
        if self.error.is_some() {
            return;
        }
        let mut scratch = Vec::with_capacity(4096);
        let mut ser = V2DeflateSerializer::new();
        let result = (|| -> std::io::Result<()> {
            let mut log = IntervalLogWriterBuilder::new()
                .add_comment(&format!("quadfdi latency: {}, ns", self.tag))
                .with_max_value_divisor(1000.0)
                .begin_log_with(&mut scratch, &mut ser)
                .map_err(std::io::Error::other)?;
            log.write_histogram(
                h,
                std::time::Duration::from_secs_f64(self.written as f64 * self.interval_s),
                std::time::Duration::from_secs_f64(self.interval_s),
                hdrhistogram::serialization::interval_log::Tag::new(&self.tag),
            )
            .map_err(std::io::Error::other)?;
            drop(log);
            // The header once; afterwards only the interval's own line.
            let text = String::from_utf8_lossy(&scratch);
            for line in text.lines() {
                let header = line.starts_with('#') || line.starts_with('"');
                if self.written == 0 || !header {
                    writeln!(self.out, "{line}")?;
                }
            }
            Ok(())
        })();
        self.written += 1;
        if let Err(e) = result {
            self.error = Some(e);
        }
    }
}

impl LatencyRecorder {
    /// A recorder of the whole-run histogram only.
    pub fn new() -> Self {
        Self {
            total: new_hist(),
            current: new_hist(),
            in_interval: 0,
            interval_len: u64::MAX,
            log: None,
        }
    }

    /// A recorder that also writes `path` as a V2 interval log tagged `tag`, one histogram per
    /// `interval_len` samples, each spanning `interval_s` seconds.
    pub fn with_interval_log(
        path: &std::path::Path,
        tag: &str,
        interval_len: u64,
        interval_s: f64,
    ) -> std::io::Result<Self> {
        Ok(Self {
            interval_len: interval_len.max(1),
            log: Some(IntervalLog {
                out: std::io::BufWriter::new(std::fs::File::create(path)?),
                tag: tag.to_string(),
                interval_s,
                written: 0,
                error: None,
            }),
            ..Self::new()
        })
    }

    /// Record one latency, ns. Never allocates (but once an interval: it writes the interval
    /// log).
    pub fn record(&mut self, ns: u64) {
        self.total.saturating_record(ns.max(1));
        let Some(log) = self.log.as_mut() else {
            return;
        };
        self.current.saturating_record(ns.max(1));
        self.in_interval += 1;
        if self.in_interval >= self.interval_len {
            log.write(&self.current);
            self.current.reset();
            self.in_interval = 0;
        }
    }

    /// Write the last partial interval and flush the interval log; its first error, if any.
    pub fn finish_log(&mut self) -> std::io::Result<()> {
        let Some(log) = self.log.as_mut() else {
            return Ok(());
        };
        if self.in_interval > 0 {
            log.write(&self.current);
            self.current.reset();
            self.in_interval = 0;
        }
        if let Some(e) = log.error.take() {
            return Err(e);
        }
        log.out.flush()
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
    pub fn write_hgrm(&self, w: impl Write) -> std::io::Result<()> {
        // Buffered: the table is written a few bytes at a time (one syscall each unbuffered).
        let mut w = std::io::BufWriter::new(w);
        write_percentiles(&self.total, &mut w)?;
        w.flush()
    }
}

impl Default for LatencyRecorder {
    fn default() -> Self {
        Self::new()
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
        let dir = std::env::temp_dir().join(format!("quadfdi-latency-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("d.hlog");
        let mut r = LatencyRecorder::with_interval_log(&path, "detection_loop", 100, 0.1).unwrap();
        for i in 0..250u64 {
            r.record(1000 + i * 10);
        }
        r.finish_log().unwrap();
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
        let log = std::fs::read_to_string(&path).unwrap();
        assert_eq!(
            log.matches("#[MaxValueDivisor").count(),
            1,
            "one header: {log}"
        );
        assert_eq!(
            log.lines()
                .filter(|l| l.starts_with("Tag=detection_loop"))
                .count(),
            3,
            "{log}"
        );
    }
}
