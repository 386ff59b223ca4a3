//! Adaptive thresholds δ = k_σ·σ (thesis eq. 4.24).
//!
//! σ is learned on the ground while disarmed (Welford mean/variance of the residual, §5.1.1) and
//! then updated online in flight from the residual's **fast fluctuations**: the exponentially
//! weighted mean of `(x_k − x_{k−D})²/2` (D = [`DIFF_TICKS`] at 1 kHz, the same 20 ms at any
//! rate: [`diff_span`]), which is σ² for noise and is blind to anything that drifts slowly,
//! while δ is compared with the raw residual. Four rules keep a developing fault from teaching
//! the threshold to accept it:
//! 0. a drifting residual — a motor wearing from healthy, a loosening propeller — does not move
//!    σ at all (a variance about a running mean would take in the mean's lag behind the drift:
//!    a 1 %/s loss ramp grew the roll-rate threshold 2.3× and δ_w 3× before it was declared),
//!    and the raw residual eventually crosses δ;
//! 1. a sample updates σ only while it is inside `gate·δ` and no fault is suspected or declared;
//! 2. σ may grow at most to `cap` times the ground value (or the floor), so slow drift cannot
//!    inflate it without bound;
//! 3. the update is slow (time constant seconds) against detection (milliseconds).
//!
//! A floor keeps δ meaningful in the noise-free "normal" condition.

/// Ticks at 1 kHz between the two samples whose difference measures the noise (the residual
/// filters' correlation is a few ticks; a drift moves by next to nothing in 20 ms). Also the
/// longest span a [`Delay`] holds.
pub const DIFF_TICKS: usize = 20;

/// The span of the noise differences at `rate`: the same 20 ms as [`DIFF_TICKS`] at 1 kHz (at
/// least one tick; at most [`DIFF_TICKS`], so above 1 kHz the span is shorter than 20 ms).
///
/// Why a duration and not a count: at a Crazyflie log's 101 Hz, 20 ticks are 0.2 s, over which
/// the W of a vehicle rocking off its feet after the lift-off swing by tenths. A propeller cut
/// from take-off then taught δ_w that swing as noise — up to the cap, four times the floor (0.48 against
/// 0.12) — and its declaration waited 1–2 s for δ_w to come back down (docs/TUNING.md, "The
/// noise span is a duration").
pub fn diff_span(rate: crate::rate::Rate) -> usize {
    rate.ticks_usize(DIFF_TICKS).clamp(1, DIFF_TICKS)
}

/// A residual's last `span` samples.
#[derive(Debug, Clone, Copy)]
pub struct Delay {
    v: [f64; DIFF_TICKS],
    span: usize,
    head: usize,
    n: usize,
}

impl Default for Delay {
    fn default() -> Self {
        Self::new()
    }
}

impl Delay {
    /// Empty, spanning [`DIFF_TICKS`].
    pub fn new() -> Self {
        Self::spanning(DIFF_TICKS)
    }

    /// Empty, spanning `span` samples (1 to [`DIFF_TICKS`]; clamped).
    pub fn spanning(span: usize) -> Self {
        Self {
            v: [0.0; DIFF_TICKS],
            span: span.clamp(1, DIFF_TICKS),
            head: 0,
            n: 0,
        }
    }

    /// Push `x`; the sample it displaces (`span` old), once there is one.
    pub fn push(&mut self, x: f64) -> Option<f64> {
        let old = (self.n == self.span).then_some(self.v[self.head]);
        self.v[self.head] = x;
        self.head = (self.head + 1) % self.span;
        self.n = (self.n + 1).min(self.span);
        old
    }
}

/// One residual channel's threshold.
#[derive(Debug, Clone, Copy)]
pub struct AdaptiveThreshold {
    k_sigma: f64,
    floor: f64,
    gate: f64,
    cap: f64,
    alpha: f64,
    n: u64,
    mean: f64,
    m2: f64,
    flight_var: f64,
    delay: Delay,
}

impl AdaptiveThreshold {
    /// `k_sigma` multiplier, `floor` smallest δ, `tau_s`/`h_s` online time constant and step;
    /// the noise differences [`DIFF_TICKS`] apart ([`Self::spanning`] for another span).
    pub fn new(k_sigma: f64, floor: f64, tau_s: f64, h_s: f64) -> Self {
        Self {
            k_sigma,
            floor,
            gate: 2.0,
            cap: 4.0,
            alpha: h_s / tau_s,
            n: 0,
            mean: 0.0,
            m2: 0.0,
            flight_var: 0.0,
            delay: Delay::new(),
        }
    }

    /// The same threshold with its noise differences `span` samples apart ([`diff_span`]).
    pub fn spanning(mut self, span: usize) -> Self {
        self.delay = Delay::spanning(span);
        self
    }

    /// Ground σ (0 before any sample).
    pub fn ground_sigma(&self) -> f64 {
        if self.n < 2 {
            0.0
        } else {
            (self.m2 / (self.n - 1) as f64).sqrt()
        }
    }

    /// Learn from a ground sample (disarmed).
    pub fn learn_ground(&mut self, x: f64) {
        if !x.is_finite() {
            return;
        }
        self.n += 1;
        let d = x - self.mean;
        self.mean += d / self.n as f64;
        self.m2 += d * (x - self.mean);
        self.flight_var = self.ground_sigma().powi(2);
    }

    /// Learn from a flight sample when `allowed` (no suspicion, no declared fault).
    pub fn learn_flight(&mut self, x: f64, allowed: bool) {
        let Some(old) = self.delay.push(x) else {
            return;
        };
        self.learn_difference(x - old, allowed);
    }

    /// Learn from a difference `d = x_k − x_{k−D}` of one of this threshold's residuals (for a
    /// threshold shared by several residuals, each with its own delay line).
    pub fn learn_difference(&mut self, d: f64, allowed: bool) {
        if !allowed
            || !d.is_finite()
            || d.abs() > self.gate * self.delta() * core::f64::consts::SQRT_2
        {
            return;
        }
        self.flight_var += self.alpha * (0.5 * d * d - self.flight_var);
        let ceiling = self.cap * self.ground_sigma().max(self.floor / self.k_sigma);
        self.flight_var = self.flight_var.min(ceiling * ceiling);
    }

    /// Current σ.
    pub fn sigma(&self) -> f64 {
        self.flight_var.sqrt().max(self.ground_sigma())
    }

    /// Current δ = max(k_σ·σ, floor).
    pub fn delta(&self) -> f64 {
        (self.k_sigma * self.sigma()).max(self.floor)
    }
}

/// The adaptive thresholds of every residual the FDI evaluates: the three attitude-rate
/// residuals it decides on, the three attitude residuals it reports, and the health channel's δ_w
/// (learned from `1 − W_new` of all four motors).
#[derive(Debug, Clone, Copy)]
pub struct Thresholds {
    rate: [AdaptiveThreshold; 3],
    att: [AdaptiveThreshold; 3],
    w: AdaptiveThreshold,
    /// Each motor's `1 − W_new`, for the health threshold's differences.
    w_delay: [Delay; 4],
}

impl Thresholds {
    /// From the FDI's tuning, stepped at `rate`.
    pub fn new(cfg: &crate::FdiConfig, rate: crate::rate::Rate) -> Self {
        let (h_s, span) = (rate.h(), diff_span(rate));
        let threshold = |k_sigma, floor| {
            AdaptiveThreshold::new(k_sigma, floor, cfg.learn_tau_s, h_s).spanning(span)
        };
        Self {
            rate: [threshold(cfg.k_sigma_rate, cfg.floor_rate_radps); 3],
            att: [threshold(cfg.k_sigma_att, cfg.floor_att_rad); 3],
            w: threshold(cfg.k_sigma_w, cfg.floor_w),
            w_delay: [Delay::spanning(span); 4],
        }
    }

    /// Learn the residuals' σ from a sample taken where the vehicle is known healthy (on the
    /// ground, or the flight baseline of an FDI that rejoined a flying vehicle).
    pub fn learn_baseline(&mut self, rate: &[f64; 3], att: &[f64; 3]) {
        for i in 0..3 {
            self.rate[i].learn_ground(rate[i]);
            self.att[i].learn_ground(att[i]);
        }
    }

    /// Online update in flight, when `allowed` (nothing suspected or declared).
    pub fn learn_flight(
        &mut self,
        rate: &[f64; 3],
        att: &[f64; 3],
        w_new: &[f64; 4],
        allowed: bool,
    ) {
        for i in 0..3 {
            self.rate[i].learn_flight(rate[i], allowed);
            self.att[i].learn_flight(att[i], allowed);
        }
        for (m, w) in w_new.iter().enumerate() {
            let x = 1.0 - w;
            if let Some(old) = self.w_delay[m].push(x) {
                self.w.learn_difference(x - old, allowed);
            }
        }
    }

    /// δ of the rate residuals, rad/s.
    pub fn rate_delta(&self) -> [f64; 3] {
        core::array::from_fn(|i| self.rate[i].delta())
    }

    /// δ of the attitude residuals, rad.
    pub fn att_delta(&self) -> [f64; 3] {
        core::array::from_fn(|i| self.att[i].delta())
    }

    /// The health threshold δ_w.
    pub fn w_delta(&self) -> f64 {
        self.w.delta()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ground_learning_sets_k_sigma_times_sigma() {
        let mut t = AdaptiveThreshold::new(5.0, 0.0, 2.0, 1e-3);
        for i in 0..10_000 {
            t.learn_ground(if i % 2 == 0 { 0.01 } else { -0.01 });
        }
        assert!((t.delta() - 0.05).abs() < 1e-4, "{}", t.delta());
    }

    #[test]
    fn the_noise_differences_span_20_ms_at_any_rate() {
        use crate::rate::Rate;
        let at = |hz| diff_span(Rate::new(hz).unwrap());
        assert_eq!(diff_span(Rate::THESIS), DIFF_TICKS);
        assert_eq!(
            (at(101.0), at(500.0), at(50.0), at(4000.0)),
            (2, 10, 1, DIFF_TICKS)
        );
        // A Crazyflie log's W rocking at 2 Hz by ±0.15 for two seconds after the lift-off (the
        // vehicle leaving its feet, the position controller's first climb) over its noise
        // (±0.01): 20 samples apart (0.2 s at 101 Hz) the rocking reads as noise and lifts δ
        // to four times its 0.12 floor; 20 ms apart it leaves δ at the floor.
        let h = 1.0 / 101.0;
        let delta_after = |span| {
            let mut t = AdaptiveThreshold::new(5.0, 0.12, 2.0, h).spanning(span);
            for k in 0..200 {
                let rocking = 0.15 * (core::f64::consts::TAU * 2.0 * k as f64 * h).sin();
                t.learn_flight(0.7 + rocking + if k % 2 == 0 { 0.01 } else { -0.01 }, true);
            }
            t.delta()
        };
        assert_eq!(delta_after(at(101.0)), 0.12);
        assert!(delta_after(DIFF_TICKS) > 0.4, "{}", delta_after(DIFF_TICKS));
        // And the FDI's own thresholds at that rate take the span from it: four W rocking so
        // leave δ_w at its floor.
        let rate = Rate::new(101.0).unwrap();
        let cfg = crate::FdiConfig {
            k_sigma_w: 5.0,
            floor_w: 0.12,
            learn_tau_s: 2.0,
            ..Default::default()
        };
        let mut fdi = Thresholds::new(&cfg, rate);
        for k in 0..200 {
            let rocking = 0.15 * (core::f64::consts::TAU * 2.0 * k as f64 * h).sin();
            let w = 0.7 + rocking + if k % 2 == 0 { 0.01 } else { -0.01 };
            fdi.learn_flight(&[0.0; 3], &[0.0; 3], &[w; 4], true);
        }
        assert_eq!(fdi.w_delta(), 0.12);
    }

    #[test]
    fn a_developing_fault_cannot_teach_the_threshold_to_accept_it() {
        let mut t = AdaptiveThreshold::new(5.0, 0.0, 2.0, 1e-3);
        for i in 0..2000 {
            t.learn_ground(if i % 2 == 0 { 0.01 } else { -0.01 });
        }
        let d0 = t.delta();
        // A bias creeping up from 0 to 10σ over 100 s, while "allowed".
        for k in 0..100_000 {
            let bias = 0.1 * k as f64 / 100_000.0;
            t.learn_flight(bias + if k % 2 == 0 { 0.01 } else { -0.01 }, true);
        }
        assert!(
            t.delta() <= 4.0 * d0 + 1e-12,
            "bounded growth: {} vs {}",
            t.delta(),
            d0
        );
        assert!(
            0.1 > t.delta(),
            "the final bias {} still exceeds δ {}",
            0.1,
            t.delta()
        );
    }
}
