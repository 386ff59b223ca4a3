//! SVG figures (plotters) for report.html: stacked panels of time series with event markers, and
//! latency percentile curves in the HdrHistogram style.
//!
//! Series are decimated to at most [`MAX_POINTS`] points by keeping each bucket's minimum and
//! maximum, so a one-tick spike (a residual crossing, a flag) survives while a 120 s run at
//! 1 kHz stays a page of a few hundred kilobytes.

use anyhow::{Result, anyhow};
use plotters::prelude::*;

/// Points kept per series.
pub const MAX_POINTS: usize = 1200;

/// Motors 1–4 (blue, orange, teal, purple: none of them a marker's red or green).
pub const MOTOR: [RGBColor; 4] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
    RGBColor(148, 103, 189),
];
/// References and true values (dashed).
pub const REFERENCE: RGBColor = RGBColor(110, 110, 110);
/// Thresholds, the 1 ms budget, fault onsets.
pub const ALARM: RGBColor = RGBColor(214, 39, 40);
/// Detections.
pub const DETECTION: RGBColor = RGBColor(44, 160, 44);
/// Fault flags.
pub const FLAG: RGBColor = RGBColor(140, 86, 75);

/// One line.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend text.
    pub name: String,
    /// Colour.
    pub color: RGBColor,
    /// Drawn thin and dashed (references, thresholds).
    pub dashed: bool,
    /// (x, y), x increasing.
    pub points: Vec<(f64, f64)>,
}

impl Series {
    /// A series from samples, decimated.
    pub fn new(
        name: impl Into<String>,
        color: RGBColor,
        points: impl Iterator<Item = (f64, f64)>,
    ) -> Self {
        Self {
            name: name.into(),
            color,
            dashed: false,
            points: decimate(points.collect(), MAX_POINTS),
        }
    }

    /// Drawn dashed.
    pub fn dashed(mut self) -> Self {
        self.dashed = true;
        self
    }
}

/// A vertical line across every panel (fault onset, detection).
#[derive(Debug, Clone)]
pub struct Marker {
    /// x, s.
    pub x: f64,
    /// Colour.
    pub color: RGBColor,
    /// Legend text.
    pub label: String,
}

/// One panel of a stacked figure.
#[derive(Debug, Clone)]
pub struct Panel {
    /// Caption.
    pub title: String,
    /// y axis description.
    pub y_label: String,
    /// Lines.
    pub series: Vec<Series>,
    /// Fixed y range (values outside are clipped to it); automatic when `None`.
    pub y_range: Option<(f64, f64)>,
}

/// Keep at most `max` points: for each bucket its first, minimum and maximum points in x order.
pub fn decimate(points: Vec<(f64, f64)>, max: usize) -> Vec<(f64, f64)> {
    if points.len() <= max || max < 4 {
        return points;
    }
    let buckets = max / 2;
    let per = points.len().div_ceil(buckets);
    let mut out = Vec::with_capacity(buckets * 2 + 1);
    for chunk in points.chunks(per) {
        let (mut lo, mut hi) = (0, 0);
        for (i, p) in chunk.iter().enumerate() {
            if p.1 < chunk[lo].1 {
                lo = i;
            }
            if p.1 > chunk[hi].1 {
                hi = i;
            }
        }
        let (a, b) = if lo <= hi { (lo, hi) } else { (hi, lo) };
        out.push(chunk[a]);
        if b != a {
            out.push(chunk[b]);
        }
    }
    if let (Some(last), Some(&end)) = (out.last(), points.last())
        && *last != end
    {
        out.push(end);
    }
    out
}

fn range(panel: &Panel) -> (f64, f64) {
    if let Some(r) = panel.y_range {
        return r;
    }
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for p in panel.series.iter().flat_map(|s| s.points.iter()) {
        if p.1.is_finite() {
            lo = lo.min(p.1);
            hi = hi.max(p.1);
        }
    }
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    // A flat line still gets a readable axis.
    let pad = ((hi - lo) * 0.08).max(0.02 * hi.abs().max(lo.abs()).max(1.0));
    (lo - pad, hi + pad)
}

fn err(e: impl std::fmt::Display) -> anyhow::Error {
    anyhow!("drawing a figure: {e}")
}

type Chart<'a, 'b> = ChartContext<
    'a,
    SVGBackend<'b>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// The legend every figure uses: upper left, on a light box.
fn draw_legend<'a, 'b: 'a>(chart: &mut Chart<'a, 'b>) -> Result<()> {
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .label_font(("sans-serif", 12))
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(180, 180, 180))
        .draw()
        .map_err(err)
}

/// Stacked panels sharing the x axis `[x0, x1]` (s), with `markers` drawn on each. Returns the SVG.
pub fn stacked(panels: &[Panel], markers: &[Marker], x0: f64, x1: f64) -> Result<String> {
    let mut svg = String::new();
    let height = 40 + 210 * panels.len() as u32;
    {
        let root = SVGBackend::with_string(&mut svg, (960, height)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let areas = root.split_evenly((panels.len().max(1), 1));
        for (panel, area) in panels.iter().zip(areas.iter()) {
            let (y0, y1) = range(panel);
            let mut chart = ChartBuilder::on(area)
                .caption(&panel.title, ("sans-serif", 15))
                .margin(6)
                .x_label_area_size(30)
                .y_label_area_size(70)
                .build_cartesian_2d(x0..x1.max(x0 + 1e-3), y0..y1)
                .map_err(err)?;
            chart
                .configure_mesh()
                .x_desc("t [s]")
                .y_desc(panel.y_label.as_str())
                .light_line_style(RGBColor(235, 235, 235))
                .label_style(("sans-serif", 12))
                .draw()
                .map_err(err)?;
            for m in markers {
                let c = m.color;
                chart
                    .draw_series(DashedLineSeries::new(
                        [(m.x, y0), (m.x, y1)],
                        4,
                        3,
                        c.stroke_width(1),
                    ))
                    .map_err(err)?
                    .label(m.label.as_str())
                    .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], c));
            }
            for s in &panel.series {
                let c = s.color;
                let style = c.stroke_width(if s.dashed { 1 } else { 2 });
                let pts = s.points.iter().map(|&(x, y)| (x, y.clamp(y0, y1)));
                let anno = if s.dashed {
                    chart
                        .draw_series(DashedLineSeries::new(pts, 5, 3, style))
                        .map_err(err)?
                } else {
                    chart
                        .draw_series(LineSeries::new(pts, style))
                        .map_err(err)?
                };
                anno.label(s.name.as_str())
                    .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], c));
            }
            draw_legend(&mut chart)?;
        }
        root.present().map_err(err)?;
    }
    Ok(svg)
}

/// Percentile curve of each named histogram (ns), x = percentile on the 1/(1 − q) log axis that
/// HdrHistogram's plotter uses, y in µs.
pub fn percentiles(curves: &[(&str, &hdrhistogram::Histogram<u64>)]) -> Result<String> {
    let mut lines: Vec<Series> = Vec::new();
    for (i, (name, h)) in curves.iter().enumerate() {
        if h.is_empty() {
            continue;
        }
        let pts: Vec<(f64, f64)> = h
            .iter_quantiles(4)
            .map(|v| {
                let q: f64 = v.quantile_iterated_to().min(0.999_999);
                (
                    (1.0 / (1.0 - q)).log10(),
                    v.value_iterated_to() as f64 / 1e3,
                )
            })
            .collect();
        lines.push(Series {
            name: (*name).to_string(),
            color: MOTOR[i % MOTOR.len()],
            dashed: false,
            points: pts,
        });
    }
    let x1 = lines
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.0))
        .fold(3.0_f64, f64::max)
        .min(6.0);
    let y1 = lines
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.1))
        .fold(1.0_f64, f64::max)
        * 1.05;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (960, 420)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let mut chart = ChartBuilder::on(&root)
            .caption("Latency by percentile", ("sans-serif", 15))
            .margin(8)
            .x_label_area_size(34)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..x1, 0.0..y1)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("percentile")
            .y_desc("latency [µs]")
            .x_labels(7)
            .x_label_formatter(&|x| {
                let q = 100.0 * (1.0 - 10f64.powf(-x));
                if q < 99.0 {
                    format!("{q:.0}%")
                } else {
                    format!("{q:.4}%")
                        .trim_end_matches('0')
                        .trim_end_matches('.')
                        .to_string()
                        + "%"
                }
            })
            .light_line_style(RGBColor(235, 235, 235))
            .label_style(("sans-serif", 12))
            .draw()
            .map_err(err)?;
        // 1 ms budget line.
        let budget = ALARM;
        if y1 > 1000.0 {
            chart
                .draw_series(DashedLineSeries::new(
                    [(0.0, 1000.0), (x1, 1000.0)],
                    5,
                    3,
                    budget.stroke_width(1),
                ))
                .map_err(err)?
                .label("1 ms budget")
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], budget));
        }
        for s in &lines {
            let c = s.color;
            chart
                .draw_series(LineSeries::new(s.points.iter().copied(), c.stroke_width(2)))
                .map_err(err)?
                .label(s.name.as_str())
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], c));
        }
        draw_legend(&mut chart)?;
        root.present().map_err(err)?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimation_keeps_a_one_sample_spike_and_the_ends() {
        let mut v: Vec<(f64, f64)> = (0..100_000).map(|i| (i as f64, 0.0)).collect();
        v[54_321].1 = 7.0;
        let d = decimate(v, 1000);
        assert!(d.len() <= 1001, "{} points", d.len());
        assert!(d.iter().any(|p| p.1 == 7.0), "the spike survives");
        assert_eq!(d.first().unwrap().0, 0.0);
        assert_eq!(d.last().unwrap().0, 99_999.0);
        assert!(d.windows(2).all(|w| w[0].0 < w[1].0), "x stays increasing");
    }

    #[test]
    fn a_figure_draws_its_series() {
        let p = Panel {
            title: "roll".into(),
            y_label: "deg".into(),
            series: vec![Series::new(
                "roll",
                MOTOR[0],
                (0..5000).map(|i| (i as f64 * 1e-3, (i as f64 * 1e-2).sin())),
            )],
            y_range: None,
        };
        let m = Marker {
            x: 2.0,
            color: ALARM,
            label: "onset".into(),
        };
        let svg = stacked(&[p], &[m], 0.0, 5.0).unwrap();
        assert!(svg.starts_with("<svg"), "{}", &svg[..40]);
        assert!(svg.contains("<polyline"), "a line is drawn");
        assert!(svg.contains("\nroll\n"), "the legend names the series");
    }
}
