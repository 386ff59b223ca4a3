//! Total rotor loss study: each motor lost for good, in hover and in the square, over
//! several seeds, disturbed condition, in-process. Prints one row per run and the tally: how many
//! were detected and classified total, how fast, and how many landed in one piece.
//! `cargo run --release -p monitor-proc --example total_loss -- [seeds]` (default 5: 40 runs;
//! seed k loses the rotor at 14 + 2k s and a fraction: 16.1 s … 34.4 s for seeds 1–10).
use monitor_proc::campaign::DISTURBED;
use monitor_proc::inprocess::{RunOptions, run};
use shared_types::Scenario;

fn main() {
    let seeds: u64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(5);
    println!(
        "{:<8} {:>5} {:>5} | {:>8} {:>9} {:>8} | {:>9} {:>9} {:>3}",
        "mission", "motor", "seed", "det s", "kind", "cls s", "max err m", "outcome", "FA"
    );
    let (mut n, mut landed, mut total, mut fa_runs) = (0, 0, 0, 0);
    let mut cls = Vec::new();
    for kind in ["hover", "square"] {
        for motor in 1..=4 {
            for seed in 1..=seeds {
                // Onsets spread over the mission (16.1, 18.3, … s), and 20 s after the onset to
                // hold, land (≈ 13 s after the loss) and disarm.
                let onset = 14.0 + 2.0 * seed as f64 + (seed * 137 % 1000) as f64 / 1000.0;
                let duration = onset + 20.0;
                let text = format!(
                    "name = \"total\"\nduration_s = {}\nseed = {seed}\n\n[mission]\nkind = \"{kind}\"\n\n{DISTURBED}\n[[fault]]\nmotor = {motor}\nkind = \"total\"\nstart_s = {onset}\n",
                    duration
                );
                let s = Scenario::from_toml_str(&text, "total_loss").expect("valid scenario");
                let r = run(&s, RunOptions::default()).report;
                let f = &r.faults[0];
                n += 1;
                let t = &r.tracking;
                if t.landed && !t.crashed {
                    landed += 1;
                }
                if f.kind_classified.as_deref() == Some("total") && f.isolation_correct {
                    total += 1;
                }
                if r.false_alarms > 0 {
                    fa_runs += 1;
                }
                if let Some(c) = f.classification_time_s {
                    cls.push(c);
                }
                println!(
                    "{kind:<8} {motor:>5} {seed:>5} | {:>8} {:>9} {:>8} | {:>9.1} {:>9} {:>3}",
                    f.detection_time_s.map_or("-".into(), |x| format!("{x:.3}")),
                    f.kind_classified.as_deref().unwrap_or("-"),
                    f.classification_time_s
                        .map_or("-".into(), |x| format!("{x:.3}")),
                    t.pos_max_err_m,
                    t.outcome(),
                    r.false_alarms
                );
            }
        }
    }
    cls.sort_by(f64::total_cmp);
    println!(
        "{n} runs: classified total on the right motor {total}/{n} (classification {}–{} s), \
         landed in one piece {landed}/{n}, runs with a false alarm {fa_runs}",
        cls.first().map_or("-".into(), |x| format!("{x:.3}")),
        cls.last().map_or("-".into(), |x| format!("{x:.3}")),
    );
}
