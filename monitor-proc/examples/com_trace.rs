//! Exploration: fly a scenario in-process and print every `STEP`-th tick the FDI's learned
//! centre-of-mass offset, its trim, W and the Thau rate residuals.
//! `cargo run --release -p monitor-proc --example com_trace -- SCENARIO.toml [FROM_S] [TO_S] [STEP]`
use controller_proc::Controller;
use fdi_proc::Fdi;
use plant_proc::Plant;
use shared_types::Scenario;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let s = Scenario::from_file(std::path::Path::new(&a[1])).unwrap_or_else(|e| panic!("{e}"));
    let from: f64 = a.get(2).and_then(|x| x.parse().ok()).unwrap_or(0.0);
    let to: f64 = a.get(3).and_then(|x| x.parse().ok()).unwrap_or(f64::MAX);
    let step: u64 = a.get(4).and_then(|x| x.parse().ok()).unwrap_or(100);
    // QUADFDI_BLIND=1: the FDI never declares (to watch what its observers see).
    let cfg = if std::env::var_os("QUADFDI_BLIND").is_some() {
        fdi_proc::FdiConfig {
            persist_ticks: u32::MAX,
            cusum_ref_w: 0.0,
            ..Default::default()
        }
    } else {
        fdi_proc::FdiConfig::default()
    };
    let (mut plant, mut ctrl, mut fdi) = (
        Plant::new(&s),
        Controller::new(&s),
        Fdi::with_config(&s, cfg),
    );
    let (mut cmd, mut health) = (None, None);
    for _ in 0..s.ticks() {
        let sensor = plant.sense();
        let c = ctrl.step(&sensor, health.as_ref());
        let h = fdi.step(&sensor, cmd.as_ref());
        let t = sensor.tick as f64 * 1e-3;
        if sensor.tick % step == 0 && t >= from && t <= to {
            let o = fdi.com_offset_m();
            println!(
                "t {t:7.3} z {:+.2} s {:.3} com [{:+.2} {:+.2}] mm hub {:.1} mm trim {:.4} W {:?} r {:?} mask {} thr {:?}",
                -sensor.pos_ned_m[2],
                ctrl.thrust_scale(),
                o[0] * 1e3,
                o[1] * 1e3,
                fdi.hub_height_m() * 1e3,
                fdi.trim(),
                h.health_w.map(|w| (w * 1000.0).round() / 1000.0),
                h.residual_radps.map(|w| (w * 1000.0).round() / 1000.0),
                h.fault_mask,
                c.throttle
            );
        }
        cmd = Some(c);
        health = Some(h);
        plant.apply(&c);
        plant.step();
    }
}
