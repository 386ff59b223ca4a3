//! Diagnosis at any moment: faults that begin before take-off, during the climb and settling,
//! and slow wear from a healthy motor, in the disturbed condition (thesis Table 5.1), each on
//! every motor over several seeds, in-process. Prints one row per class: when it was declared
//! (after the onset; for a weak motor, after lift-off; for wear, after the loss passed 5 %),
//! whether the FDI's first declaration named the right motor, the magnitude error, and for wear
//! how closely γ̂ followed the ramp while it ran. (A fault that begins before the lift-off is
//! timed from the lift-off: nothing can be seen of a motor while the ground carries the vehicle.)
//! `cargo run --release -p monitor-proc --example any_moment -- [seeds]`
use monitor_proc::campaign::DISTURBED;
use monitor_proc::inprocess::{RunOptions, run};
use shared_types::Scenario;

/// One class of the table.
struct Class {
    name: &'static str,
    /// `[[fault]]` text for motor `m`, seed index `i`.
    fault: fn(u8, u64) -> String,
    /// Measure the detection from.
    from: From,
    /// The ramp's rate, 1/s (wear), for following and the 5 % point.
    rate: fn(u64) -> f64,
}

#[derive(Clone, Copy, PartialEq)]
enum From {
    /// The later of the onset and the lift-off (report.json `detection_airborne_s`).
    Airborne,
    /// The loss passing 5 %.
    FivePercent,
}

const TAKEOFF_S: f64 = 2.0;

fn classes() -> Vec<Class> {
    vec![
        Class {
            name: "20 % step during the spin-up, 0–0.6 s after the take-off command (still on the ground)",
            fault: |m, i| step(m, TAKEOFF_S + 0.067 * i as f64, 0.8),
            from: From::Airborne,
            rate: |_| 0.0,
        },
        Class {
            name: "20 % step in the climb and settling, 0.65–3 s after the take-off command",
            fault: |m, i| step(m, TAKEOFF_S + 0.65 + 0.26 * i as f64, 0.8),
            from: From::Airborne,
            rate: |_| 0.0,
        },
        Class {
            name: "10–40 % weak motor from t = 0 (before take-off)",
            fault: |m, i| step(m, 0.0, 1.0 - (0.10 + 0.03 * i as f64)),
            from: From::Airborne,
            rate: |_| 0.0,
        },
        Class {
            name: "ramp 1.0 → 0.7 over 30 s (1 %/s, from healthy)",
            fault: |m, _| ramp(m, 20.0, 0.7, 30.0),
            from: From::FivePercent,
            rate: |_| 0.01,
        },
        Class {
            name: "ramp 1.0 → 0.8 over 60 s (0.33 %/s, from healthy)",
            fault: |m, _| ramp(m, 20.0, 0.8, 60.0),
            from: From::FivePercent,
            rate: |_| 0.2 / 60.0,
        },
        Class {
            name: "wear 0.2–3 %/s from healthy to 30 % lost",
            fault: |m, i| ramp(m, 20.0, 0.7, 0.3 / wear_rate(i)),
            from: From::FivePercent,
            rate: wear_rate,
        },
    ]
}

/// 0.2 %/s … 3 %/s over the seed index (geometric).
fn wear_rate(i: u64) -> f64 {
    0.002 * (15.0f64).powf(i as f64 / 9.0)
}

fn step(m: u8, start: f64, w: f64) -> String {
    format!(
        "[[fault]]\nmotor = {m}\nkind = \"step\"\nstart_s = {start:.3}\neffectiveness = {w:.3}\n"
    )
}

fn ramp(m: u8, start: f64, end_w: f64, dur: f64) -> String {
    format!(
        "[[fault]]\nmotor = {m}\nkind = \"ramp\"\nstart_s = {start:.3}\neffectiveness = 1.0\nend_effectiveness = {end_w:.3}\nduration_s = {dur:.3}\n"
    )
}

fn percentile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(((v.len() as f64 - 1.0) * q).round() as usize)
        .copied()
        .unwrap_or(f64::NAN)
}

/// What one class's flights add up to.
#[derive(Default)]
struct Row {
    runs: u32,
    declared: u32,
    isolated: u32,
    false_alarms: u32,
    after_lift: Vec<f64>,
    detection: Vec<f64>,
    magnitude: Vec<f64>,
    follow: Vec<f64>,
}

/// The scenario of class `c` on motor `m`, seed index `i`.
fn scenario(c: &Class, m: u8, i: u64) -> Scenario {
    let text = format!(
        "name = \"any-moment\"\nduration_s = 75.0\nseed = {}\n[mission]\nkind = \"square\"\ntakeoff_at_s = {TAKEOFF_S}\n{DISTURBED}\n{}",
        300 + i,
        (c.fault)(m, i)
    );
    Scenario::from_toml_str(&text, "any_moment").expect("valid scenario")
}

/// The worst |γ̂ − γ| of motor `m`, pp, from 1 s after the declaration at `at` to the ramp's end.
fn off_the_ramp(out: &monitor_proc::inprocess::RunOutput, s: &Scenario, m: u8, at: f64) -> f64 {
    let end = s.faults[0]
        .change_times(s.duration_s)
        .get(1)
        .copied()
        .unwrap_or(s.duration_s);
    let k = usize::from(m - 1);
    out.scorer
        .records()
        .iter()
        .filter(|x| {
            let t = x.tick as f64 * 1e-3;
            t >= at + 1.0 && t <= end
        })
        .map(|x| (f64::from(x.gamma_est[k]) - (1.0 - f64::from(x.w_true[k]))).abs() * 100.0)
        .fold(0.0, f64::max)
}

impl Row {
    /// Fly class `c` on motor `m`, seed index `i`, and add it up.
    fn fly(&mut self, c: &Class, m: u8, i: u64) {
        let s = scenario(c, m, i);
        let out = run(&s, RunOptions::default());
        let r = &out.report;
        self.runs += 1;
        self.false_alarms += r.false_alarms;
        let f = &r.faults[0];
        if !f.detected {
            return;
        }
        self.declared += 1;
        self.isolated += u32::from(f.isolation_correct);
        let at = f.onset_s + f.detection_time_s.unwrap_or(0.0);
        let airborne = f.detection_airborne_s.unwrap_or(0.0);
        let lift = r.tracking.liftoff_s.unwrap_or(0.0);
        self.after_lift.push(s.faults[0].start_s - lift);
        if !f.isolation_correct
            || r.false_alarms > 0
            || (c.from == From::Airborne && airborne > 0.05)
            || f.magnitude_error_pp.is_some_and(|e| e > 2.0)
        {
            eprintln!(
                "  {}: seed {} motor {m}: onset {:.3} s, lift-off {lift:.3} s, first declaration {:?}, magnitude error {:?} pp, {} false alarms",
                c.name,
                300 + i,
                f.onset_s,
                r.declarations.first(),
                f.magnitude_error_pp,
                r.false_alarms
            );
        }
        let rate = (c.rate)(i);
        self.detection.push(match c.from {
            From::Airborne => airborne,
            From::FivePercent => at - (s.faults[0].start_s + 0.05 / rate),
        });
        self.magnitude.extend(f.magnitude_error_pp);
        if rate > 0.0 {
            self.follow.push(off_the_ramp(&out, &s, m, at));
        }
    }

    fn print(&mut self, name: &str) {
        let fmt = |v: &mut Vec<f64>, unit: &str| {
            if v.is_empty() {
                "-".to_string()
            } else {
                format!(
                    "{:.2} / {:.2} {unit}",
                    percentile(v, 0.5),
                    percentile(v, 1.0)
                )
            }
        };
        let follow = if self.follow.is_empty() {
            "-".into()
        } else {
            format!("{:.2} pp", percentile(&mut self.follow, 1.0))
        };
        println!(
            "| {name} | {:+.2} … {:+.2} s | {} | {} | {} | {} | {} | {follow} | {} |",
            percentile(&mut self.after_lift, 0.0),
            percentile(&mut self.after_lift, 1.0),
            self.runs,
            self.declared,
            self.isolated,
            fmt(&mut self.detection, "s"),
            fmt(&mut self.magnitude, "pp"),
            self.false_alarms
        );
    }
}

fn main() {
    let seeds: u64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(10);
    println!("disturbed condition, {seeds} seeds × 4 motors per class, in-process\n");
    println!(
        "| fault | onset after lift-off | runs | declared | isolated (first declaration) | declared after, median / worst | magnitude error, median / worst | γ̂ off the ramp while it runs, worst | false alarms |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for c in classes() {
        let mut row = Row::default();
        for i in 0..seeds {
            for m in 1..=4u8 {
                row.fly(&c, m, i);
            }
        }
        row.print(c.name);
    }
}
