//! The summary of a random-flight study, as a flight engineer reads it: false alarms per flight
//! hour, and per fault class and size the isolation rate from the FDI's own output, the
//! detection-time distribution (median, p95, worst) and the magnitude error; every failing flight
//! with the scenario file that reproduces it. Written as `summary.json`, `summary.txt` (with the
//! outcome table) and `summary.html`.

use super::{Band, FaultClass, Verdict, band};
use crate::artifacts::{STYLE, esc};
use serde::Serialize;
use std::fmt::Write as _;

/// Median, 95th percentile and worst of a sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Spread {
    /// Median.
    pub median: f64,
    /// 95th percentile (nearest rank).
    pub p95: f64,
    /// Largest value.
    pub worst: f64,
}

impl Spread {
    /// The spread of `v` (`None` if empty).
    pub fn of(mut v: Vec<f64>) -> Option<Self> {
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        let rank = |q: f64| v[((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1];
        Some(Self {
            median: rank(0.5),
            p95: rank(0.95),
            worst: v[v.len() - 1],
        })
    }
}

/// One fault class and size band.
#[derive(Debug, Clone, Serialize)]
pub struct SizeRow {
    /// Fault class.
    pub class: FaultClass,
    /// Size band, as in the table.
    pub size: String,
    /// Flights.
    pub flights: u32,
    /// Flights whose fault was declared on its motor.
    pub detected: u32,
    /// Flights whose first declaration after the onset named the faulty motor.
    pub isolated: u32,
    /// `isolated / flights`.
    pub isolation_rate: f64,
    /// Detection time from the later of onset and lift-off, ms.
    pub detection_ms: Option<Spread>,
    /// Magnitude error of losses of effectiveness, pp.
    pub magnitude_pp: Option<Spread>,
    /// Flights with a false alarm.
    pub flights_with_false_alarms: u32,
}

/// A flight that was not as it should be.
#[derive(Debug, Clone, Serialize)]
pub struct Failing {
    /// Index in the study.
    pub index: u64,
    /// Its reproducing scenario file, relative to the study folder.
    pub scenario_file: String,
    /// What went wrong.
    pub what: Vec<String>,
}

/// The whole study.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Master seed.
    pub master_seed: u64,
    /// Flights flown.
    pub flights: u64,
    /// Simulated flight time, h.
    pub flight_hours: f64,
    /// Wall time, s.
    pub wall_s: f64,
    /// Threads used.
    pub threads: usize,
    /// Every plant effect drawn too (`--effects`).
    pub effects: bool,
    /// False alarms (flag episodes on healthy motors) in all flights.
    pub false_alarms: u64,
    /// `false_alarms / flight_hours`.
    pub false_alarms_per_flight_hour: f64,
    /// Flights with at least one false alarm.
    pub flights_with_false_alarms: u64,
    /// Flights that were as they should be.
    pub all_right: u64,
    /// By fault class and size.
    pub by_size: Vec<SizeRow>,
    /// Every flight not as it should be.
    pub failing: Vec<Failing>,
}

impl Summary {
    /// Sum `verdicts` up.
    pub fn of(
        verdicts: &[Verdict],
        master_seed: u64,
        flight_hours: f64,
        wall_s: f64,
        threads: usize,
        effects: bool,
    ) -> Self {
        let false_alarms: u64 = verdicts.iter().map(|v| u64::from(v.false_alarms)).sum();
        Self {
            master_seed,
            flights: verdicts.len() as u64,
            flight_hours,
            wall_s,
            threads,
            effects,
            false_alarms,
            false_alarms_per_flight_hour: false_alarms as f64 / flight_hours.max(1e-9),
            flights_with_false_alarms: verdicts.iter().filter(|v| v.false_alarms > 0).count()
                as u64,
            all_right: verdicts.iter().filter(|v| v.passed()).count() as u64,
            by_size: by_size(verdicts),
            failing: verdicts
                .iter()
                .filter(|v| !v.passed())
                .map(|v| Failing {
                    index: v.index,
                    scenario_file: format!("failures/{}.toml", v.scenario),
                    what: v.failures(),
                })
                .collect(),
        }
    }

    /// The head lines of summary.txt.
    pub fn head(&self) -> String {
        format!(
            "{} random flights{}, master seed {}, {:.1} flight hours\n\
             false alarms: {} in {:.1} flight hours ({:.2} per flight hour; {} flight(s) with one)\n\
             wall time: {:.0} s on {} thread(s)\n",
            self.flights,
            if self.effects {
                " with every plant effect"
            } else {
                ""
            },
            self.master_seed,
            self.flight_hours,
            self.false_alarms,
            self.flight_hours,
            self.false_alarms_per_flight_hour,
            self.flights_with_false_alarms,
            self.wall_s,
            self.threads
        )
    }

    /// The per-size table (markdown).
    pub fn size_table(&self) -> String {
        let mut s = String::from(
            "| fault | size | flights | isolated (rate) | detection median / p95 / worst | magnitude error median / worst | with false alarms |\n\
             |---|---|---|---|---|---|---|\n",
        );
        for r in &self.by_size {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} ({:.1} %) | {} | {} | {} |",
                r.class.name(),
                r.size,
                r.flights,
                r.isolated,
                100.0 * r.isolation_rate,
                r.detection_ms.map_or("-".into(), |d| format!(
                    "{:.0} / {:.0} / {:.0} ms",
                    d.median, d.p95, d.worst
                )),
                r.magnitude_pp.map_or("-".into(), |m| format!(
                    "{:.2} / {:.2} pp",
                    m.median, m.worst
                )),
                r.flights_with_false_alarms
            );
        }
        s
    }

    /// summary.html: the head, the per-size table and the failing flights with links to their
    /// reproducers.
    pub fn html(&self) -> String {
        let mut h = String::with_capacity(1 << 14);
        let _ = write!(
            h,
            "<!DOCTYPE html><html lang=en><head><meta charset=utf-8><title>quadfdi random flights</title>\
             <style>{STYLE}</style></head><body><h1>Random flights</h1><p>{}</p>\
             <p>Files: <a href=\"summary.json\">summary.json</a> · <a href=\"summary.txt\">summary.txt</a> · \
             <a href=\"flights.json\">flights.json</a></p><table><tr><th class=l>fault</th><th>size</th>\
             <th>flights</th><th>isolated</th><th>detection median / p95 / worst [ms]</th>\
             <th>magnitude error median / worst [pp]</th><th>with false alarms</th></tr>",
            esc(&self.head()).replace('\n', "<br>")
        );
        for r in &self.by_size {
            let _ = write!(
                h,
                "<tr><td class=l>{}</td><td>{}</td><td>{}</td><td>{} ({:.1} %)</td><td>{}</td><td>{}</td><td>{}</td></tr>",
                r.class.name(),
                esc(&r.size),
                r.flights,
                r.isolated,
                100.0 * r.isolation_rate,
                r.detection_ms.map_or("–".into(), |d| format!(
                    "{:.0} / {:.0} / {:.0}",
                    d.median, d.p95, d.worst
                )),
                r.magnitude_pp.map_or("–".into(), |m| format!(
                    "{:.2} / {:.2}",
                    m.median, m.worst
                )),
                if r.flights_with_false_alarms == 0 {
                    "0".into()
                } else {
                    format!("<span class=bad>{}</span>", r.flights_with_false_alarms)
                }
            );
        }
        h.push_str("</table><h2>Flights not as they should be</h2><table><tr><th class=l>flight</th><th class=l>what</th></tr>");
        for f in &self.failing {
            let _ = write!(
                h,
                "<tr><td class=l><a href=\"{0}\">{0}</a></td><td class=l>{1}</td></tr>",
                esc(&f.scenario_file),
                esc(&f.what.join("; "))
            );
        }
        h.push_str("</table></body></html>\n");
        h
    }
}

/// The rows by fault class and size band, in class order.
fn by_size(verdicts: &[Verdict]) -> Vec<SizeRow> {
    use std::collections::BTreeMap;
    let mut groups: BTreeMap<(FaultClass, Band), Vec<&Verdict>> = BTreeMap::new();
    for v in verdicts {
        groups
            .entry((v.class, band(v.class, v.size)))
            .or_default()
            .push(v);
    }
    groups
        .into_iter()
        .map(|((class, size), vs)| {
            let n = vs.len() as u32;
            let isolated = vs.iter().filter(|v| v.isolated).count() as u32;
            SizeRow {
                class,
                size: size.to_string(),
                flights: n,
                detected: vs.iter().filter(|v| v.detected).count() as u32,
                isolated,
                isolation_rate: f64::from(isolated) / f64::from(n.max(1)),
                detection_ms: Spread::of(
                    vs.iter()
                        .filter(|v| v.isolated)
                        .filter_map(|v| v.detection_s.map(|t| t * 1e3))
                        .collect(),
                ),
                magnitude_pp: Spread::of(vs.iter().filter_map(|v| v.magnitude_pp).collect()),
                flights_with_false_alarms: vs.iter().filter(|v| v.false_alarms > 0).count() as u32,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spread_takes_the_nearest_rank() {
        let s = Spread::of((1..=100).map(f64::from).collect()).unwrap();
        assert_eq!((s.median, s.p95, s.worst), (50.0, 95.0, 100.0));
        assert_eq!(Spread::of(vec![]), None);
        let one = Spread::of(vec![3.0]).unwrap();
        assert_eq!((one.median, one.p95, one.worst), (3.0, 3.0, 3.0));
    }
}
