//! Controller fault tolerance: a step loss at 20 s with an ideal FDI, with and without
//! the eq. 4.27 allocation, normal and disturbed conditions.
//! `cargo run --release -p monitor-proc --example ft_table`
use monitor_proc::campaign::DISTURBED;
use monitor_proc::inprocess::{FdiMode, RunOptions, run};
use shared_types::Scenario;

fn main() {
    println!(
        "{:<10} {:<10} {:>6} {:>5} | {:>9} {:>9} {:>8} {:>5} | {:>9} {:>9} {:>8} {:>5}",
        "condition",
        "motor",
        "loss",
        "",
        "FT rms",
        "FT max",
        "FT ret",
        "done",
        "noFT rms",
        "noFT max",
        "noFT ret",
        "done"
    );
    for (cond, dist) in [("normal", ""), ("disturbed", DISTURBED)] {
        for loss in [0.2, 0.4, 0.6, 0.8] {
            for m in 1..=4 {
                let text = format!(
                    "name = \"ft\"\nduration_s = 60.0\nseed = 7\n{dist}\n[[fault]]\nmotor = {m}\nkind = \"step\"\nstart_s = 20.0\neffectiveness = {:.2}\n",
                    1.0 - loss
                );
                let s = Scenario::from_toml_str(&text, "ft").unwrap();
                let ft = run(
                    &s,
                    RunOptions {
                        fdi: FdiMode::Ideal,
                        fault_tolerant: true,
                        ..RunOptions::default()
                    },
                )
                .report
                .tracking;
                let no = run(
                    &s,
                    RunOptions {
                        fdi: FdiMode::Ideal,
                        fault_tolerant: false,
                        ..RunOptions::default()
                    },
                )
                .report
                .tracking;
                println!(
                    "{:<10} {:<10} {:>5.0}% {:>5} | {:>9.3} {:>9.3} {:>8.3} {:>5} | {:>9.3} {:>9.3} {:>8.3} {:>5}",
                    cond,
                    m,
                    loss * 100.0,
                    "",
                    ft.pos_rms_m,
                    ft.pos_max_err_m,
                    ft.return_error_m,
                    ft.mission_completed,
                    no.pos_rms_m,
                    no.pos_max_err_m,
                    no.return_error_m,
                    no.mission_completed
                );
            }
        }
    }
}
