//! Small discrete filters used by the observers. All state is fixed-size: nothing allocates
//! after construction (the window's buffer is allocated once, in `new`).

pub use shared_types::num::Lpf1;

/// Second-order Butterworth low-pass (bilinear transform, prewarped), direct form II transposed.
#[derive(Debug, Clone, Copy)]
pub struct Butter2 {
    b: [f64; 3],
    a: [f64; 2],
    z: [f64; 2],
    init: bool,
}

impl Butter2 {
    /// Cut-off `fc_hz` at sample rate `fs_hz`.
    pub fn new(fc_hz: f64, fs_hz: f64) -> Self {
        let k = (core::f64::consts::PI * fc_hz / fs_hz).tan();
        let q = core::f64::consts::FRAC_1_SQRT_2;
        let norm = 1.0 / (1.0 + k / q + k * k);
        let b0 = k * k * norm;
        Self {
            b: [b0, 2.0 * b0, b0],
            a: [2.0 * (k * k - 1.0) * norm, (1.0 - k / q + k * k) * norm],
            z: [0.0; 2],
            init: false,
        }
    }
    /// Filter one sample; the first sample initialises the filter at steady state.
    pub fn update(&mut self, x: f64) -> f64 {
        if !self.init {
            // Steady state for a constant input x: y = x.
            self.z[1] = self.b[2] * x - self.a[1] * x;
            self.z[0] = self.b[1] * x - self.a[0] * x + self.z[1];
            self.init = true;
        }
        let y = self.b[0] * x + self.z[0];
        self.z[0] = self.b[1] * x - self.a[0] * y + self.z[1];
        self.z[1] = self.b[2] * x - self.a[1] * y;
        y
    }
    /// Start over at steady state for a constant input `x`, whatever came before.
    pub fn settle(&mut self, x: f64) {
        self.init = false;
        self.update(x);
    }
    /// Forget the history (the next sample re-initialises).
    pub fn reset(&mut self) {
        self.init = false;
    }
}

/// Fixed-length sliding window with running mean (for the windowed averages μ(·) of eq. 4.25)
/// and running least-squares line (for following a loss that changes).
#[derive(Debug, Clone)]
pub struct Window {
    buf: Box<[f64]>,
    head: usize,
    len: usize,
    sum: f64,
    /// Σ x_i·g_i with x = 0 for the newest sample, −1 for the one before, …
    sxg: f64,
}

impl Window {
    /// A window of `n` samples (allocated here, once).
    pub fn new(n: usize) -> Self {
        Self {
            buf: vec![0.0; n.max(1)].into_boxed_slice(),
            head: 0,
            len: 0,
            sum: 0.0,
            sxg: 0.0,
        }
    }
    /// Push a sample, dropping the oldest when full.
    pub fn push(&mut self, x: f64) {
        let n = self.buf.len();
        if self.len == n {
            let old = self.buf[self.head];
            self.sum -= old;
            self.sxg += (n as f64 - 1.0) * old;
        } else {
            self.len += 1;
        }
        // Every sample already held moves one step back (x − 1); the new one sits at x = 0.
        self.sxg -= self.sum;
        self.buf[self.head] = x;
        self.sum += x;
        self.head = (self.head + 1) % n;
    }

    /// The least-squares line through the samples held, as (its value at the newest sample, its
    /// slope per sample); `None` with fewer than two samples.
    pub fn trend(&self) -> Option<(f64, f64)> {
        if self.len < 2 {
            return None;
        }
        let n = self.len as f64;
        // x = 0, −1, …, −(n − 1).
        let sx = -n * (n - 1.0) / 2.0;
        let sxx = (n - 1.0) * n * (2.0 * n - 1.0) / 6.0;
        let den = n * sxx - sx * sx;
        let slope = (n * self.sxg - sx * self.sum) / den;
        let at_newest = (self.sum - slope * sx) / n;
        Some((at_newest, slope))
    }
    /// Mean of the samples held (0 when empty). The running sum is recomputed on wrap-around to
    /// keep rounding error from accumulating.
    pub fn mean(&self) -> f64 {
        if self.len == 0 {
            0.0
        } else {
            self.sum / self.len as f64
        }
    }
    /// True when the window holds `n` samples.
    pub fn full(&self) -> bool {
        self.len == self.buf.len()
    }
    /// Number of samples held.
    pub fn len(&self) -> usize {
        self.len
    }
    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
    /// Empty the window.
    pub fn clear(&mut self) {
        self.len = 0;
        self.head = 0;
        self.sum = 0.0;
        self.sxg = 0.0;
    }
    /// Re-sum the buffer (call now and then; O(n)): rounding cannot accumulate.
    pub fn resum(&mut self) {
        let n = self.buf.len();
        let (mut sum, mut sxg) = (0.0, 0.0);
        for i in 0..self.len {
            let v = self.buf[(self.head + n - 1 - i) % n];
            sum += v;
            sxg -= i as f64 * v;
        }
        (self.sum, self.sxg) = (sum, sxg);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn butterworth_passes_dc_and_attenuates_above_cutoff() {
        let mut f = Butter2::new(20.0, 1000.0);
        let mut y = 0.0;
        for _ in 0..500 {
            y = f.update(1.0);
        }
        assert!((y - 1.0).abs() < 1e-12);
        let mut f = Butter2::new(20.0, 1000.0);
        let mut peak: f64 = 0.0;
        for k in 0..2000 {
            let x = (2.0 * core::f64::consts::PI * 200.0 * k as f64 / 1000.0).sin();
            let y = f.update(x);
            if k > 1000 {
                peak = peak.max(y.abs());
            }
        }
        assert!(
            peak < 0.015,
            "200 Hz through a 20 Hz 2nd-order filter: {peak}"
        );
    }

    #[test]
    fn window_trend_follows_a_line_while_sliding() {
        let mut w = Window::new(100);
        for k in 0..250 {
            w.push(0.2 + 0.001 * f64::from(k));
            if k % 37 == 0 {
                w.resum();
            }
        }
        let (v, slope) = w.trend().unwrap();
        assert!((v - (0.2 + 0.249)).abs() < 1e-9, "value {v}");
        assert!((slope - 0.001).abs() < 1e-12, "slope {slope}");
    }

    #[test]
    fn window_mean_slides() {
        let mut w = Window::new(3);
        for x in [1.0, 2.0, 3.0, 10.0] {
            w.push(x);
        }
        assert!(w.full());
        assert!((w.mean() - 5.0).abs() < 1e-12);
        w.resum();
        assert!((w.mean() - 5.0).abs() < 1e-12);
    }
}
