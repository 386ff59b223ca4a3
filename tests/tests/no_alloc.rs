//! Nothing on the 1 kHz path allocates. A counting global allocator watches 10,000 ticks
//! of each loop body (plant, controller, FDI, scoring) after start-up.

use controller_proc::Controller;
use fdi_proc::Fdi;
use monitor_proc::score::Scorer;
use plant_proc::Plant;
use shared_types::{CommandSample, HealthSample, Scenario};
use std::alloc::{GlobalAlloc, Layout, System};

struct Counting;
thread_local! {
    // Per test thread, so tests running side by side do not count each other's allocations.
    static THREAD_ALLOCS: core::cell::Cell<u64> = const { core::cell::Cell::new(0) };
}

fn count() {
    let _ = THREAD_ALLOCS.try_with(|c| c.set(c.get() + 1));
}

fn thread_allocs() -> u64 {
    THREAD_ALLOCS.with(|c| c.get())
}

#[allow(unsafe_code)]
// SAFETY: forwards every call unchanged to the system allocator; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        count();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        count();
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations in 10,000 ticks of every loop body from 15 s (after take-off and the start of
/// the mission, where allocating is allowed: the mission, windows), and the loops' state after.
fn allocations_after_start_up(s: &Scenario) -> (u64, Controller, HealthSample) {
    let start = thread_allocs();
    let mut plant = Plant::new(s);
    let mut ctrl = Controller::new(s);
    let mut fdi = Fdi::new(s);
    let mut scorer = Scorer::new(s);
    let mut cmd = CommandSample::zeroed();
    let mut health = HealthSample::zeroed();
    let mut tick =
        |n: u64, plant: &mut Plant, ctrl: &mut Controller, fdi: &mut Fdi, scorer: &mut Scorer| {
            for _ in 0..n {
                let sensor = plant.sense();
                let truth = plant.truth();
                let c = ctrl.step(&sensor, Some(&health));
                health = fdi.step(&sensor, Some(&cmd));
                scorer.record(&truth, &c, Some(&health));
                cmd = c;
                plant.apply(&cmd);
                plant.step();
            }
        };
    tick(15_000, &mut plant, &mut ctrl, &mut fdi, &mut scorer);
    let before = thread_allocs();
    assert!(before > start, "the counter sees this thread's allocations");
    tick(10_000, &mut plant, &mut ctrl, &mut fdi, &mut scorer);
    let after = thread_allocs();
    (after - before, ctrl, health)
}

#[test]
fn ten_thousand_ticks_of_every_loop_body_allocate_nothing() {
    // 10,000 ticks across the fault at 20 s: detection and estimation included.
    let (n, _, health) = allocations_after_start_up(&Scenario::builtin_default());
    assert_eq!(n, 0, "{n} allocations on the 1 kHz path");
    assert!(health.fault_mask != 0, "the window included the detection");
}

#[test]
fn a_total_rotor_loss_and_relaxed_hover_allocate_nothing() {
    // Across the loss at 20 s: classification, the switch to the two-rotor law, the tumble,
    // the spin-up and the hold.
    let path = format!(
        "{}/../scenarios/beyond/total-m2-square-disturbed.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let s = Scenario::from_file(std::path::Path::new(&path)).unwrap();
    let (n, ctrl, _) = allocations_after_start_up(&s);
    assert_eq!(n, 0, "{n} allocations on the 1 kHz path");
    assert_eq!(ctrl.relaxed(), Some(1), "the window included the switch");
}
