//! Step costs: one 1 kHz tick of each library, measured by criterion on a realistic
//! state (the default disturbed scenario, flown to mid-mission first).
//! `cargo bench -p monitor-proc --bench steps`

use controller_proc::Controller;
use criterion::{Criterion, criterion_group, criterion_main};
use fdi_proc::Fdi;
use monitor_proc::score::Scorer;
use plant_proc::Plant;
use shared_types::{CommandSample, HealthSample, Scenario};
use std::hint::black_box;

/// Fly `ticks` ticks in-process and return the three libraries in that state.
fn flown(s: &Scenario, ticks: u64) -> (Plant, Controller, Fdi, CommandSample, HealthSample) {
    let mut plant = Plant::new(s);
    let mut ctrl = Controller::new(s);
    let mut fdi = Fdi::new(s);
    let mut cmd = CommandSample::zeroed();
    let mut health = HealthSample::zeroed();
    for _ in 0..ticks {
        let sensor = plant.sense();
        let c = ctrl.step(&sensor, Some(&health));
        health = fdi.step(&sensor, Some(&cmd));
        cmd = c;
        plant.apply(&cmd);
        plant.step();
    }
    (plant, ctrl, fdi, cmd, health)
}

fn steps(c: &mut Criterion) {
    let s = Scenario::builtin_default();
    let (plant, ctrl, fdi, cmd, health) = flown(&s, 15_000);
    let mut g = c.benchmark_group("step");
    {
        let mut p = plant.clone();
        g.bench_function("plant (RK4 step + sensors)", |b| {
            b.iter(|| {
                p.apply(black_box(&cmd));
                p.step();
                black_box(p.sense())
            })
        });
    }
    {
        let mut p = plant.clone();
        let mut k = ctrl.clone();
        g.bench_function("controller", |b| {
            b.iter(|| {
                let sensor = p.sense();
                black_box(k.step(black_box(&sensor), Some(&health)))
            })
        });
    }
    {
        let mut p = plant.clone();
        let mut f = fdi.clone();
        g.bench_function("fdi", |b| {
            b.iter(|| {
                let sensor = p.sense();
                black_box(f.step(black_box(&sensor), Some(&cmd)))
            })
        });
    }
    {
        let mut p = plant.clone();
        let mut sc = Scorer::new(&Scenario {
            duration_s: 1e5,
            ..s.clone()
        });
        g.bench_function("scoring (record one tick)", |b| {
            b.iter(|| {
                let t = p.truth();
                sc.record(black_box(&t), &cmd, Some(&health));
            })
        });
        let _ = p.sense();
    }
    g.finish();
}

criterion_group!(benches, steps);
criterion_main!(benches);
