//! Relaxed hover: flying on two rotors after one rotor is lost for good.
//!
//! A quadrotor that has lost one rotor cannot hold its heading: three (or two) rotors cannot
//! balance their drag torques and still carry the weight. What it can still do is keep its
//! *thrust direction* — the body z axis — where the position loop wants it while it spins about
//! that axis. That is the "relaxed hover" of Mueller & D'Andrea, *Stability and control of a
//! quadrocopter despite the complete loss of one, two, or three propellers* (ICRA 2014); this
//! module flies their two-opposing-propeller solution:
//!
//! - the rotor **opposite** the dead one is stopped as well (`CommandSample::motor_stop`: spun
//!   down to 0, not left at the 1,203 RPM idle of throttle 0, whose 0.08 N no rotor could
//!   cancel). The two survivors sit
//!   on the other diagonal, so together they give no torque about that diagonal, and the
//!   vehicle's symmetric equilibrium is a steady spin about its body z axis with z along the
//!   desired thrust. (Keeping the opposite rotor is M&D's single-failure solution; it can only
//!   push one way about the survivors' diagonal, so its equilibrium needs the vehicle tilted
//!   off its z axis — more thrust margin and a model of the tilt. The opposite-rotor shutdown is
//!   also what Freddi, Lanzon & Longhi use, IFAC 2011.)
//! - The spin rate is set by the survivors' drag torque against the aerodynamic yaw damping
//!   (the plant's `YAW_DAMPING_NMS`): `r̄ = (d/k)·T/c_ψ` ≈ 15 rad/s at hover for this
//!   vehicle. It is not controlled; its sign is the survivors' spin direction.
//! - **Reduced attitude.** With `n = Rᵀ·b_d` the desired thrust direction seen in the body frame
//!   (b_d from the outer loop, NED), `n = (n_x, n_y, ≈1)` and ṅ = −ω × n. Linearised about the
//!   spin `ω = (0, 0, r)`, with the Euler equations of the plant and the motor lag:
//!
//!   ```text
//!   ṅx = r·ny − q           ṗ = −(Izz − Iyy)/Ixx · r·q + τx(u)/Ixx
//!   ṅy = −r·nx + p          q̇ = −(Ixx − Izz)/Iyy · r·p + τy(u)/Iyy
//!   u̇  = (u_c − u)/τ_m      u = T_a − T_b, the survivors' thrust difference
//!   ```
//!
//!   One input drives a 5-state system; the spin couples the two tilt axes, which makes it
//!   controllable for r ≠ 0 (at r = 0 the axis along the survivors' diagonal has no torque).
//!   The gain is LQR on the zero-order-hold discretisation at the 1 kHz tick, solved at
//!   construction for a table of spin rates ([`R_MIN`]..[`R_MAX`]) by the structure-preserving
//!   doubling algorithm; the step interpolates it at the measured r. Nothing on the 1 kHz path
//!   solves, allocates or can fail.
//! - **Collective** `T = f_d · b3` as in normal flight, split as `T_a = (T + u)/2`,
//!   `T_b = (T − u)/2`, the differential first when a rotor saturates.
//! - **Spin-up.** The switch finds the vehicle not spinning and tumbling at 2–3.5 rad/s about
//!   the survivors' diagonal (what the opposite rotor did in the ~20 ms before it was stopped).
//!   Until the spin reaches [`R_MIN`] a PD steers the one axis the pair has torque about, with
//!   the survivors at full thrust, the fastest spin-up there is (see `allocate`); then the LQR.
//!   The controller holds the point for a while and lands (crate root, `RELAXED_HOLD_S`).

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};
use shared_types::num::clamp;
use shared_types::{TICK_S, VehicleParams};

type M5 = SMatrix<f64, 5, 5>;
type V5 = SVector<f64, 5>;

/// Smallest spin rate of the gain table, rad/s. Below it the spin-up law steers the one axis the
/// pair has torque about (the LQR's model, coupled by the spin, does not hold near r = 0, and
/// its gain there grows without bound).
pub const R_MIN: f64 = 3.0;
/// Largest spin rate of the gain table, rad/s.
pub const R_MAX: f64 = 40.0;
const N_GAINS: usize = 39;
const R_STEP: f64 = (R_MAX - R_MIN) / (N_GAINS - 1) as f64;

/// LQR weights: tilt error (per component of n, ≈ rad), body rates p, q (rad/s), the modelled
/// differential thrust (N, not weighted), and the commanded differential thrust (N). Bryson's
/// rule around 0.1 rad, 2 rad/s and 5 N (insensitive: docs/TUNING.md, "Relaxed hover").
const Q_TILT: f64 = 100.0;
const Q_RATE: f64 = 0.25;
const R_U: f64 = 0.04;

/// Spin-up law's P gain on the tilt about the pair's torque axis, 1/s, and its rate gain, 1/s
/// (normal flight's roll/pitch pair, see the crate's gain table).
const SPINUP_KP: f64 = 7.5;
const SPINUP_KD: f64 = 19.2;

/// The relaxed-hover law for one dead rotor.
#[derive(Debug, Clone)]
pub struct RelaxedHover {
    dead: usize,
    off: usize,
    pair: [usize; 2],
    kt: f64,
    tau_m: f64,
    thrust_min: f64,
    thrust_max: f64,
    /// Sign of the spin the survivors' drag torque drives (their yaw row of eq. 2.22).
    spin_sign: f64,
    gains: [[f64; 5]; N_GAINS],
    /// Unit torque direction of `u` in the body xy plane and the torque per newton, N·m/N.
    axis: [f64; 2],
    torque_per_n: f64,
    /// Moment of inertia about `axis`, kg·m².
    inertia_axis: f64,
    /// The spin has reached [`R_MIN`] once (the spin-up boost is over for good: after
    /// touchdown the spin stops, and a boost then would lift the vehicle off again).
    spun_up: bool,
    /// Modelled actual differential thrust (first-order motor lag of the commanded one), N.
    u_lag: f64,
}

/// Continuous-time linear model at spin rate `r` for torque `(tx, ty)` per newton of `u`.
fn linear_model(r: f64, inertia: [f64; 3], tx: f64, ty: f64, tau_m: f64) -> (M5, V5) {
    let [ixx, iyy, izz] = inertia;
    #[rustfmt::skip]
    let a = M5::from_row_slice(&[
        0.0, r, 0.0, -1.0, 0.0,
        -r, 0.0, 1.0, 0.0, 0.0,
        0.0, 0.0, 0.0, -(izz - iyy) / ixx * r, tx / ixx,
        0.0, 0.0, -(ixx - izz) / iyy * r, 0.0, ty / iyy,
        0.0, 0.0, 0.0, 0.0, -1.0 / tau_m,
    ]);
    let b = V5::new(0.0, 0.0, 0.0, 0.0, 1.0 / tau_m);
    (a, b)
}

/// Zero-order-hold discretisation by the exponential series (h·‖A‖ ≈ 0.05: 8 terms are exact to
/// machine precision).
fn discretise(a: &M5, b: &V5, h: f64) -> (M5, V5) {
    let mut ad = M5::identity();
    let mut integral = M5::identity() * h;
    let mut term = M5::identity();
    for k in 1..=8 {
        term = term * a * (h / k as f64);
        ad += term;
        integral += term * (h / (k + 1) as f64);
    }
    (ad, integral * b)
}

/// Discrete LQR gain `K` (u = −K·x) from the discrete algebraic Riccati equation, solved by the
/// structure-preserving doubling algorithm (Chu, Fan, Lin & Wang 2004): quadratic convergence,
/// so 2⁴⁰ steps of the 1 kHz recursion in 40 iterations. `None` if it does not converge.
pub fn dlqr(ad: &M5, bd: &V5, q: &M5, r: f64) -> Option<SMatrix<f64, 1, 5>> {
    let mut a = *ad;
    let mut g = bd * bd.transpose() / r;
    let mut h = *q;
    for _ in 0..60 {
        let w = (M5::identity() + g * h).try_inverse()?;
        let a_next = a * w * a;
        let g_next = g + a * w * g * a.transpose();
        let h_next = h + a.transpose() * h * w * a;
        let change = (h_next - h).norm() / h_next.norm().max(1e-300);
        a = a_next;
        g = g_next;
        h = h_next;
        if change < 1e-12 {
            let p = h;
            let s = r + (bd.transpose() * p * bd)[0];
            return Some(bd.transpose() * p * ad / s);
        }
    }
    None
}

impl RelaxedHover {
    /// The law for the autopilot's model `p` with rotor `dead` (0-based) lost.
    pub fn new(p: &VehicleParams, dead: usize) -> Self {
        let off = (dead + 2) % 4;
        let pair = [(dead + 1) % 4, (dead + 3) % 4];
        let a = p.effectiveness();
        let k = p.kt_n_per_rpm2;
        // Rotor position from the roll and pitch rows: τφ = −y·T, τθ = x·T.
        let (xa, ya) = (a[2][pair[0]] / k, -a[1][pair[0]] / k);
        // u = T_a − T_b with the survivors opposite: τx = −ya·u, τy = xa·u.
        let (tx, ty) = (-ya, xa);
        let spin_sign = a[3][pair[0]].signum();
        let mut q = M5::zeros();
        q[(0, 0)] = Q_TILT;
        q[(1, 1)] = Q_TILT;
        q[(2, 2)] = Q_RATE;
        q[(3, 3)] = Q_RATE;
        let gains = core::array::from_fn(|i| {
            let r = spin_sign * (R_MIN + i as f64 * R_STEP);
            let (ac, bc) = linear_model(r, p.inertia_kgm2, tx, ty, p.motor_tau_s);
            let (ad, bd) = discretise(&ac, &bc, TICK_S);
            let kk = dlqr(&ad, &bd, &q, R_U).expect("relaxed-hover LQR converges for r ≠ 0");
            core::array::from_fn(|j| kk[j])
        });
        let (lo, hi) = (p.rpm_from_throttle(0), p.rpm_from_throttle(100));
        let torque_per_n = tx.hypot(ty);
        let axis = [tx / torque_per_n, ty / torque_per_n];
        let [ixx, iyy, _] = p.inertia_kgm2;
        Self {
            axis,
            torque_per_n,
            inertia_axis: axis[0] * axis[0] * ixx + axis[1] * axis[1] * iyy,
            dead,
            off,
            pair,
            kt: k,
            tau_m: p.motor_tau_s,
            thrust_min: k * lo * lo,
            thrust_max: k * hi * hi,
            spin_sign,
            gains,
            u_lag: 0.0,
            spun_up: false,
        }
    }

    /// The dead rotor (0-based).
    pub fn dead(&self) -> usize {
        self.dead
    }

    /// The rotor shut down with it (opposite, 0-based).
    pub fn off(&self) -> usize {
        self.off
    }

    /// Gain at spin rate `r` (linear interpolation in the table, clamped at its ends; a spin
    /// against the survivors' direction, seen only in the first instants, uses the first gain).
    fn gain(&self, r: f64) -> [f64; 5] {
        let s = ((self.spin_sign * r - R_MIN) / R_STEP).clamp(0.0, (N_GAINS - 1) as f64);
        let i = (s.floor() as usize).min(N_GAINS - 2);
        let f = s - i as f64;
        core::array::from_fn(|j| self.gains[i][j] * (1.0 - f) + self.gains[i + 1][j] * f)
    }

    /// Squared speeds for desired force `f_d` (NED, N: `m·(g·e3 − a_d)`), body→NED rotation
    /// `r_bn`, body rates `omega` and the survivors' thrust effectiveness `w` (1 healthy).
    /// Returns the squared speeds (RPM², dead and opposite rotor at 0), the wrench the
    /// allocation expects and whether it saturated.
    pub fn allocate(
        &self,
        f_d: &Vector3<f64>,
        r_bn: &Matrix3<f64>,
        omega: &Vector3<f64>,
        w: &[f64; 4],
    ) -> ([f64; 4], f64, bool) {
        let norm = f_d.norm().max(1e-6);
        let n = r_bn.transpose() * (f_d / norm);
        let x = [n.x, n.y, omega.x, omega.y, self.u_lag];
        let spin = self.spin_sign * omega.z;
        let mut u: f64 = if spin >= R_MIN {
            let k = self.gain(omega.z);
            -(0..5).map(|j| k[j] * x[j]).sum::<f64>()
        } else {
            // Spin-up: only the axis the pair has torque about is steered (PD, the roll/pitch
            // gains of normal flight); the tilt about the pair's own diagonal waits for the spin.
            let [ax, ay] = self.axis;
            let e = -ay * n.x + ax * n.y;
            let w_a = ax * omega.x + ay * omega.y;
            let w_des = -SPINUP_KP * e;
            let alpha = SPINUP_KD * (w_des - w_a);
            alpha * self.inertia_axis / self.torque_per_n
        };
        if !u.is_finite() {
            u = 0.0;
        }
        let b3 = r_bn.column(2);
        let mut thrust = f_d.dot(&b3).max(0.0);
        if !self.spun_up {
            // Spin-up: the survivors at full thrust (less the differential). Their drag torque,
            // and so the spin that makes the tilt about their diagonal controllable, grows with
            // thrust; the climb it causes is the price (docs/TUNING.md, "Relaxed hover").
            thrust = 2.0 * self.thrust_max;
        }
        // Differential first: the collective moves, then u shrinks, to stay within the rotors.
        let (lo, hi) = (self.thrust_min, self.thrust_max);
        let u = clamp(u, -(hi - lo), hi - lo);
        let c_min = lo + 0.5 * u.abs();
        let c_max = hi - 0.5 * u.abs();
        let c = clamp(0.5 * thrust, c_min, c_max);
        let saturated = c != 0.5 * thrust;
        let (ta, tb) = (c + 0.5 * u, c - 0.5 * u);
        let mut v = [0.0; 4];
        for (m, t) in [(self.pair[0], ta), (self.pair[1], tb)] {
            v[m] = t / (self.kt * crate::allocation::usable_effectiveness(w[m]));
        }
        (v, 2.0 * c, saturated)
    }

    /// Advance the motor-lag model with the speeds actually commanded (after the throttle's
    /// quantisation), RPM.
    pub fn commanded(&mut self, rpm_cmd: &[f64; 4], spin: f64) {
        self.spun_up |= self.spin_sign * spin >= R_MIN;
        let t = |m: usize| self.kt * rpm_cmd[m] * rpm_cmd[m];
        let u = t(self.pair[0]) - t(self.pair[1]);
        self.u_lag += (TICK_S / (self.tau_m + TICK_S)) * (u - self.u_lag);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_riccati_solution_satisfies_the_equation_and_stabilises() {
        let p = VehicleParams::default();
        let (ac, bc) = linear_model(15.0, p.inertia_kgm2, 0.1475, 0.1475, p.motor_tau_s);
        let (ad, bd) = discretise(&ac, &bc, TICK_S);
        let q = M5::from_diagonal(&V5::new(Q_TILT, Q_TILT, Q_RATE, Q_RATE, 0.0));
        let k = dlqr(&ad, &bd, &q, R_U).unwrap();
        let closed = ad - bd * k;
        // Spectral radius < 1: powers of the closed loop decay.
        let mut m = M5::identity();
        for _ in 0..20_000 {
            m *= closed;
        }
        assert!(
            m.norm() < 1e-3,
            "closed loop not stable: ‖Φ^20000‖ = {}",
            m.norm()
        );
        // The open loop is not (the spin alone does not bring the tilt back).
        let mut m = M5::identity();
        for _ in 0..20_000 {
            m *= ad;
        }
        assert!(m.norm() > 0.5);
    }

    #[test]
    fn the_dead_rotor_and_its_opposite_are_off_and_the_pair_carries_the_weight() {
        let p = VehicleParams::default();
        let weight = p.mass_kg * shared_types::GRAVITY_MPS2;
        for dead in 0..4 {
            let mut law = RelaxedHover::new(&p, dead);
            assert_eq!(law.off(), (dead + 2) % 4);
            let r = law.spin_sign * 15.0;
            let up = Vector3::new(0.0, 0.0, weight);
            // Before the spin: the survivors at full thrust.
            let (v, t, _) = law.allocate(&up, &Matrix3::identity(), &Vector3::zeros(), &[1.0; 4]);
            assert!(
                (t - 2.0 * law.thrust_max).abs() < 1e-9,
                "spin-up collective {t}"
            );
            assert_eq!(v[dead] + v[law.off()], 0.0);
            // Once spun up (latched), level and spinning at the survivors' rate, thrust wanted
            // straight up: the weight, shared.
            law.commanded(&[0.0; 4], r);
            law.commanded(&[0.0; 4], 0.0);
            let (v, t, sat) = law.allocate(
                &Vector3::new(0.0, 0.0, weight),
                &Matrix3::identity(),
                &Vector3::new(0.0, 0.0, r),
                &[1.0; 4],
            );
            assert!(!sat);
            assert_eq!(v[dead], 0.0);
            assert_eq!(v[law.off()], 0.0);
            let total: f64 = v.iter().map(|x| x * p.kt_n_per_rpm2).sum();
            assert!((total - weight).abs() < 1e-9 && (t - weight).abs() < 1e-9);
            // The survivors' drag torque drives the spin the gains were designed for.
            let yaw: f64 = (0..4).map(|m| p.effectiveness()[3][m] * v[m]).sum();
            assert!(yaw * law.spin_sign > 0.0);
        }
    }
}

#[cfg(test)]
mod flight {
    use super::*;
    use plant_proc::Plant;
    use plant_proc::dynamics::BodyState;
    use shared_types::{CommandSample, FlightMode, GRAVITY_MPS2, MotorSet, Scenario};

    /// What one flight of the law alone showed.
    struct Flown {
        worst_tilt: f64,
        final_tilt: f64,
        spin: f64,
    }

    /// The law alone on the true plant (true state, no noise, ground removed): rotor `dead`
    /// gone from t = 0, the vehicle at 10 m with a `tumble` rad/s rate about the survivors'
    /// own diagonal — the one axis no rotor can brake until the vehicle spins (the total-loss
    /// scenarios reach the switch with 2–3.5 rad/s of it) — and no spin yet.
    fn fly(dead: usize, secs: f64, tumble: f64) -> Flown {
        let text = format!(
            "name = \"t\"\nduration_s = 30.0\n[[fault]]\nmotor = {}\nkind = \"total\"\nstart_s = 0.0\n",
            dead + 1
        );
        let sc = Scenario::from_toml_str(&text, "t.toml").unwrap();
        let mut plant = Plant::new(&sc);
        plant.disable_ground();
        let p = VehicleParams::default();
        let mut law = RelaxedHover::new(&p, dead);
        let hover = (p.mass_kg * GRAVITY_MPS2 / (2.0 * p.kt_n_per_rpm2)).sqrt();
        let mut rpm = [hover; 4];
        rpm[dead] = 0.0;
        rpm[law.off()] = 0.0;
        // The survivors' diagonal, body xy: perpendicular to their torque axis.
        let [ax, ay] = law.axis;
        let mut st = BodyState::at_rest();
        st.pos.z = -10.0;
        st.omega = Vector3::new(-ay, ax, 0.0) * tumble;
        plant.set_state(st, rpm);
        let f_d = Vector3::new(0.0, 0.0, p.mass_kg * GRAVITY_MPS2);
        let mut worst: f64 = 0.0;
        let mut tilt = 0.0;
        for _ in 0..(secs / TICK_S) as usize {
            let s = *plant.state();
            let r_bn = s.body_to_ned();
            let (v, _, _) = law.allocate(&f_d, &r_bn, &s.omega, &[1.0; 4]);
            let mut cmd = CommandSample {
                mode: FlightMode::Hold as u8,
                motor_stop: MotorSet::single(dead).with(law.off()).bits(),
                ..CommandSample::zeroed()
            };
            let mut rpm_cmd = [0.0; 4];
            for m in law.pair {
                cmd.throttle[m] = p.throttle_from_rpm(v[m].max(0.0).sqrt());
                rpm_cmd[m] = p.rpm_from_throttle(cmd.throttle[m]);
            }
            law.commanded(&rpm_cmd, s.omega.z);
            plant.apply(&cmd);
            plant.step();
            tilt = plant.state().body_to_ned().m33.clamp(-1.0, 1.0).acos();
            worst = worst.max(tilt);
        }
        Flown {
            worst_tilt: worst,
            final_tilt: tilt,
            spin: plant.state().omega.z,
        }
    }

    #[test]
    fn two_rotors_hold_the_thrust_axis_and_spin_up() {
        for dead in 0..4 {
            let f = fly(dead, 6.0, 0.0);
            assert!(
                f.worst_tilt < 0.01,
                "dead {dead}: tilt reached {} rad",
                f.worst_tilt
            );
            assert!(f.spin.abs() > 10.0, "dead {dead}: spin {} rad/s", f.spin);
        }
    }

    #[test]
    fn the_tumble_left_by_the_failure_is_caught_once_the_vehicle_spins() {
        for dead in 0..4 {
            let f = fly(dead, 6.0, 3.0);
            eprintln!(
                "dead {dead}: worst tilt {:.3} rad, after 6 s {:.4} rad, spin {:.1} rad/s",
                f.worst_tilt, f.final_tilt, f.spin
            );
            assert!(
                f.worst_tilt < core::f64::consts::FRAC_PI_2,
                "dead {dead}: turned over ({} rad)",
                f.worst_tilt
            );
            assert!(
                f.final_tilt < 0.02,
                "dead {dead}: still {} rad off",
                f.final_tilt
            );
            // And the spin is the survivors' direction, as the gains assume.
            assert!(
                f.spin * law_sign(dead) > 10.0,
                "dead {dead}: spin {}",
                f.spin
            );
        }
    }

    fn law_sign(dead: usize) -> f64 {
        RelaxedHover::new(&VehicleParams::default(), dead).spin_sign
    }
}
