//! Exploration: what the FDI learned over recorded flights (docs/LOG.md logs). Per log, the
//! medians over the samples above 0.35 m of the learned centre-of-mass offset, the trim and the
//! four W; with `EVERY=N`, also every N-th sample's offset, trim, W, γ̂ and fault mask.
//! `BLIND=1`: the FDI never declares (to watch what its observers see).
//!
//!     cargo run --release -p monitor-proc --example replay_learned -- VEHICLE.toml LOG.csv...
use fdi_proc::Fdi;
use fdi_proc::rate::Rate;
use monitor_proc::flightlog::{self, LogVehicle};
use shared_types::vehicle::VehicleFile;
use std::path::Path;

fn median(mut v: Vec<f64>) -> f64 {
    shared_types::num::median(&mut v).unwrap_or(f64::NAN)
}

fn round3(x: [f64; 4]) -> [f64; 4] {
    x.map(|w| (w * 1000.0).round() / 1000.0)
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let vf = VehicleFile::load(Path::new(&a[1])).unwrap_or_else(|e| panic!("{e}"));
    let every: Option<u64> = std::env::var("EVERY").ok().and_then(|x| x.parse().ok());
    let mut cfg = fdi_proc::FdiConfig::default().tuned(&vf.fdi);
    if std::env::var_os("BLIND").is_some() {
        cfg.persist_ticks = u32::MAX;
        cfg.cusum_ref_w = 0.0;
    }
    let lv = LogVehicle {
        model: vf.params(),
        rate_hz: vf.rate_hz,
    };
    let rate = Rate::checked(vf.rate_hz).unwrap_or_else(|e| panic!("{e}"));
    for log in &a[2..] {
        let rows = flightlog::read(Path::new(log), &lv).unwrap_or_else(|e| panic!("{e}"));
        let mut fdi = Fdi::for_vehicle(vf.params(), rate, cfg);
        let (mut cx, mut cy, mut trim) = (Vec::new(), Vec::new(), Vec::new());
        let mut w: [Vec<f64>; 4] = Default::default();
        let mut prev: Option<u64> = None;
        for r in &rows {
            if prev.is_some_and(|p| r.sensor.tick > p + 1) {
                fdi.resync(&r.sensor);
            }
            prev = Some(r.sensor.tick);
            let h = fdi.step(&r.sensor, r.command.as_ref());
            let o = fdi.com_offset_m();
            let alt = -r.sensor.pos_ned_m[2];
            if every.is_some_and(|n| r.sensor.tick % n == 0) {
                println!(
                    "t {:6.2} z {alt:+.2} com [{:+5.2} {:+5.2}] mm trim {:.3} W {:?} γ̂ {:?} mask {}",
                    r.sensor.tick as f64 / vf.rate_hz,
                    o[0] * 1e3,
                    o[1] * 1e3,
                    fdi.trim(),
                    round3(h.health_w),
                    round3(h.gamma),
                    h.fault_mask
                );
            }
            if alt > 0.35 {
                cx.push(o[0] * 1e3);
                cy.push(o[1] * 1e3);
                trim.push(fdi.trim());
                for (m, wm) in w.iter_mut().enumerate() {
                    wm.push(h.health_w[m]);
                }
            }
        }
        let [w1, w2, w3, w4] = w.map(median);
        println!(
            "{log}: com [{:+5.2} {:+5.2}] mm trim {:.3} W [{w1:.3} {w2:.3} {w3:.3} {w4:.3}]",
            median(cx),
            median(cy),
            median(trim)
        );
    }
}
