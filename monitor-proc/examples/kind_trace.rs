//! Exploration: fly a scenario in-process and print, every 100 ms after the first declaration,
//! each declared motor's kind, γ̂ and its stuck test (log-likelihood ratio, excitation).
//! `cargo run --release -p monitor-proc --example kind_trace -- SCENARIO.toml [FROM_S] [TO_S]`
use controller_proc::Controller;
use fdi_proc::Fdi;
use plant_proc::Plant;
use shared_types::Scenario;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let s = Scenario::from_file(std::path::Path::new(&a[1])).unwrap_or_else(|e| panic!("{e}"));
    let from: f64 = a.get(2).and_then(|x| x.parse().ok()).unwrap_or(0.0);
    let to: f64 = a.get(3).and_then(|x| x.parse().ok()).unwrap_or(f64::MAX);
    let (mut plant, mut ctrl, mut fdi) = (Plant::new(&s), Controller::new(&s), Fdi::new(&s));
    let (mut cmd, mut health) = (None, None);
    for _ in 0..s.ticks() {
        let sensor = plant.sense();
        let truth = plant.truth();
        let c = ctrl.step(&sensor, health.as_ref());
        let h = fdi.step(&sensor, cmd.as_ref());
        let t = sensor.tick as f64 * 1e-3;
        if sensor.tick % 100 == 0 && h.fault_mask != 0 && t >= from && t <= to {
            let d = fdi.declared();
            let mut line = format!(
                "t {t:7.2} mode {} W_true {:?} |",
                c.mode,
                truth.health_w.map(|w| (w * 1000.0).round() / 1000.0)
            );
            for m in d.mask().iter() {
                let st = d.stuck_test(m);
                line += &format!(
                    " m{} {} γ̂ {:.3} llr {:+6.2} exc {:7.2} thr {:?} |",
                    m + 1,
                    d.kinds().get(m),
                    d.gamma()[m],
                    st.llr(),
                    st.excitation(),
                    c.throttle
                );
            }
            println!("{line}");
        }
        cmd = Some(c);
        health = Some(h);
        plant.apply(&c);
        plant.step();
    }
}
