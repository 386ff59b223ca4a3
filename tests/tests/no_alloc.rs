//! Issue 8: nothing on the 1 kHz path allocates. A counting global allocator watches 10,000 ticks
//! of each loop body (plant, controller, FDI, scoring) after start-up.

use controller_proc::Controller;
use fdi_proc::Fdi;
use monitor_proc::score::Scorer;
use plant_proc::Plant;
use shared_types::{CommandSample, HealthSample, Scenario};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};

struct Counting;
static ALLOCS: AtomicU64 = AtomicU64::new(0);

#[allow(unsafe_code)]
// SAFETY: forwards every call unchanged to the system allocator; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn ten_thousand_ticks_of_every_loop_body_allocate_nothing() {
    let s = Scenario::builtin_default();
    let mut plant = Plant::new(&s);
    let mut ctrl = Controller::new(&s);
    let mut fdi = Fdi::new(&s);
    let mut scorer = Scorer::new(&s);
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
    // Start-up: take off and reach the mission (allocations allowed here: the mission, windows).
    tick(15_000, &mut plant, &mut ctrl, &mut fdi, &mut scorer);
    let before = ALLOCS.load(Relaxed);
    // 10,000 ticks across the fault at 20 s: detection and estimation included.
    tick(10_000, &mut plant, &mut ctrl, &mut fdi, &mut scorer);
    let after = ALLOCS.load(Relaxed);
    assert_eq!(
        after - before,
        0,
        "{} allocations on the 1 kHz path",
        after - before
    );
    assert!(health.fault_mask != 0, "the window included the detection");
}
