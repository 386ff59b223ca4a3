//! Print fields of a recorded health.bin (docs/LAYOUT.md offsets) for ticks in a range.
//! `cargo run --release -p monitor-proc --example health_dump -- DIR/health.bin FROM TO [STEP]`
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let bytes = std::fs::read(&a[1]).expect("health.bin");
    let (from, to): (u64, u64) = (a[2].parse().unwrap(), a[3].parse().unwrap());
    let step: u64 = a.get(4).and_then(|s| s.parse().ok()).unwrap_or(1);
    let f = |b: &[u8], o: usize| f64::from_le_bytes(b[o..o + 8].try_into().unwrap());
    for b in bytes.chunks(216) {
        let tick = u64::from_le_bytes(b[0..8].try_into().unwrap());
        if tick < from || tick > to || tick % step != 0 {
            continue;
        }
        println!(
            "t {:.3} mask {:04b} ph {} r [{:+.3} {:+.3}] d [{:.3} {:.3}] W [{:.3} {:.3} {:.3} {:.3}] dw {:.3} rej {}",
            tick as f64 * 1e-3,
            b[36],
            b[38],
            f(b, 64),
            f(b, 72),
            f(b, 112),
            f(b, 120),
            f(b, 136),
            f(b, 144),
            f(b, 152),
            f(b, 160),
            f(b, 168),
            u32::from_le_bytes(b[208..212].try_into().unwrap())
        );
    }
}
