//! Dynamic-inversion complementary observer (thesis §4.3, eq. 4.17–4.23): from what the IMU
//! measured, back-compute the thrust and torques the rotors produced, compare with what the
//! commanded speeds should have produced, and express the difference per motor as thrust
//! effectiveness W_i (docs/ARCHITECTURE.md §2: W, not the ω-ratio √W of eq. 4.22).
//!
//! - Thrust (eq. 4.17, FRD): `T̂ = −m·a_z` from the accelerometer's specific force.
//! - Torque (eq. 4.18, completed with the gyroscopic term the inversion must undo):
//!   `τ̂ = I·ω̇_f + ω_f × (I·ω_f)`, `ω_f` the gyro through a 2nd-order 20 Hz Butterworth and
//!   `ω̇_f` its backward difference (§4.3.2, item 1).
//! - Expected wrench: `A·LPF(ω²_exp)`, `ω_exp` from the first-order motor model (eq. 4.23) of the
//!   commanded speeds, passed through the *same* filter so that measured and expected carry the
//!   same delay and a healthy motor reads W = 1 through transients.
//! - Per motor (eq. 4.20–4.22 in effective-ω² form): `W_i = 1 − [A⁻¹·(s·u_exp − û)]_i /
//!   (s·LPF(ω²_exp,i))`, `s` the thrust trim below.
//! - The yaw channel is filtered again at 2 Hz (both sides): `d` is 600× smaller than `l·k_t`, so
//!   1 rad/s² of gyro-derivative noise on yaw is 15 % of a motor's ω²; at 2 Hz it is 0.5 %.
//! - **Known faults.** The expected wrench includes the losses already declared (each motor's ω²
//!   scaled by 1 − γ̂ *before* the filters), so a known fault leaves W ≈ 1 on every motor instead
//!   of smearing onto its neighbours through the slow yaw channel; [`HealthEstimate::w`] reports
//!   `(1 − γ̂_i)·W_i`, the motor's total effectiveness.
//! - **Thrust trim `s`.** The autopilot's k_t is wrong by `motor_model_error`; a common scale of
//!   all four motors cannot be told from a model error, so the FDI learns it in nominal flight
//!   (as PX4's hover-thrust estimator does) and freezes it once a fault is suspected.

use crate::filters::Butter2;
use shared_types::{MotorSet, VehicleParams};

/// Gyro / accelerometer / expected-speed filter cut-off, Hz.
pub const FAST_FC_HZ: f64 = 20.0;
/// Extra yaw-channel filter cut-off, Hz.
pub const YAW_FC_HZ: f64 = 2.0;

/// What the FDI already knows of the vehicle beyond its model, for one tick of the observer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Known {
    /// Losses γ̂ already declared.
    pub gamma: [f64; 4],
    /// Thrust trim `s`.
    pub trim: f64,
    /// Roll and pitch torque the rotors do not make but the vehicle has (a centre-of-mass
    /// offset, [`crate::com`]), N·m: added to the expected torques.
    pub torque_bias: [f64; 2],
    /// The vehicle rests on the ground ([`crate::Fdi`]'s test: on the ground with the modelled
    /// collective below 3/4 of the weight, the least at which the ground effect may let it
    /// go). The contact holds the heading and takes up the
    /// rotors' yaw torque — the spin-up's reaction torque with it — so the measured yaw torque
    /// says nothing about the rotors: the yaw channel is fed what the model expects instead, and
    /// carries no ground-phase content into the first fraction of a second in the air.
    pub grounded: bool,
}

/// What the observer concluded this tick.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct HealthEstimate {
    /// Thrust effectiveness per motor (trim applied, declared losses included).
    pub w: [f64; 4],
    /// Effectiveness relative to what is already known (≈ 1 unless something new happens).
    pub w_new: [f64; 4],
    /// Measured collective thrust, N (filtered).
    pub thrust_est: f64,
    /// Collective thrust the commands should give a healthy vehicle by the FDI's model, N (filtered, untrimmed).
    pub thrust_exp: f64,
    /// Filtered expected ω² per motor, RPM² (as the observers model the motors: a motor held
    /// stuck at its own speed, a dead one at 0).
    pub omega_sq_exp: [f64; 4],
    /// Filtered ω² the commands ask of each motor, RPM² (equal to `omega_sq_exp` unless a motor
    /// is modelled stuck or dead).
    pub omega_sq_cmd: [f64; 4],
    /// What the healthy model expected minus what was measured, trimmed: collective thrust (N),
    /// roll and pitch torque (N·m) — the wrench the unknown losses took away.
    pub deficit: [f64; 3],
    /// Roll and pitch torque the model (declared losses and torque bias included) gave beyond
    /// what was measured, N·m: what a centre-of-mass offset leaves ([`crate::com`]).
    pub torque_residual: [f64; 2],
    /// [`Self::torque_residual`] through the yaw channel's 2 Hz filter, N·m: on the same time
    /// base as [`Self::yaw_residual`], so that the two can be combined
    /// ([`HealthObserver::offset_residual_beyond`]).
    pub torque_residual_slow: [f64; 2],
    /// Yaw torque the model (declared losses included) gave beyond what was measured, both
    /// sides through the 2 Hz yaw filter, N·m.
    pub yaw_residual: f64,
}

/// The dynamic-inversion health observer.
#[derive(Debug, Clone)]
pub struct HealthObserver {
    mass: f64,
    inertia: [f64; 3],
    kt: f64,
    a: [[f64; 4]; 4],
    a_inv: [[f64; 4]; 4],
    gyro_f: [Butter2; 3],
    accel_f: Butter2,
    exp_f: [Butter2; 4],
    cmd_f: [Butter2; 4],
    acc_f: [Butter2; 4],
    yaw_est: Butter2,
    yaw_exp: Butter2,
    torque_slow: [Butter2; 2],
    prev_w: [f64; 3],
    primed: bool,
    h: f64,
}

impl HealthObserver {
    /// Observer on the FDI's model, step `h` s.
    pub fn new(p: &VehicleParams, h: f64) -> Self {
        let fs = 1.0 / h;
        let fast = Butter2::new(FAST_FC_HZ, fs);
        Self {
            mass: p.mass_kg,
            inertia: p.inertia_kgm2,
            kt: p.kt_n_per_rpm2,
            a: p.effectiveness(),
            a_inv: p.effectiveness_inverse(),
            gyro_f: [fast; 3],
            accel_f: fast,
            exp_f: [fast; 4],
            cmd_f: [fast; 4],
            acc_f: [fast; 4],
            yaw_est: Butter2::new(YAW_FC_HZ, fs),
            yaw_exp: Butter2::new(YAW_FC_HZ, fs),
            torque_slow: [Butter2::new(YAW_FC_HZ, fs); 2],
            prev_w: [0.0; 3],
            primed: false,
            h,
        }
    }

    /// Forget all filter history (at take-off).
    pub fn reset(&mut self) {
        for f in self
            .gyro_f
            .iter_mut()
            .chain(self.exp_f.iter_mut())
            .chain(self.cmd_f.iter_mut())
            .chain(self.acc_f.iter_mut())
            .chain(self.torque_slow.iter_mut())
        {
            f.reset();
        }
        self.accel_f.reset();
        self.yaw_est.reset();
        self.yaw_exp.reset();
        self.primed = false;
    }

    /// One tick: gyro (rad/s), accelerometer z (m/s², FRD), the interval-mean expected ω² per
    /// motor as modelled and as commanded (RPM²), and what is already known of the vehicle.
    pub fn update(
        &mut self,
        gyro: &[f64; 3],
        accel_z: f64,
        omega_sq_exp: &[f64; 4],
        omega_sq_cmd: &[f64; 4],
        known: &Known,
    ) -> HealthEstimate {
        let Known {
            gamma,
            trim,
            torque_bias,
            grounded,
        } = *known;
        let wf: [f64; 3] = core::array::from_fn(|i| self.gyro_f[i].update(gyro[i]));
        let wdot: [f64; 3] = if self.primed {
            core::array::from_fn(|i| (wf[i] - self.prev_w[i]) / self.h)
        } else {
            [0.0; 3]
        };
        self.prev_w = wf;
        self.primed = true;
        let i = self.inertia;
        let iw = [i[0] * wf[0], i[1] * wf[1], i[2] * wf[2]];
        let tau_est = [
            i[0] * wdot[0] + (wf[1] * iw[2] - wf[2] * iw[1]),
            i[1] * wdot[1] + (wf[2] * iw[0] - wf[0] * iw[2]),
            i[2] * wdot[2] + (wf[0] * iw[1] - wf[1] * iw[0]),
        ];
        let thrust_est = -self.mass * self.accel_f.update(accel_z);
        let v_exp: [f64; 4] = core::array::from_fn(|m| self.exp_f[m].update(omega_sq_exp[m]));
        let v_cmd: [f64; 4] = core::array::from_fn(|m| self.cmd_f[m].update(omega_sq_cmd[m]));
        let v_acc: [f64; 4] =
            core::array::from_fn(|m| self.acc_f[m].update((1.0 - gamma[m]) * omega_sq_exp[m]));
        let thrust_exp: f64 = (0..4).map(|c| self.a[0][c] * v_exp[c]).sum();
        let u_exp: [f64; 4] =
            core::array::from_fn(|r| (0..4).map(|c| self.a[r][c] * v_acc[c]).sum());
        let yaw_est = self.yaw_est.update(if grounded {
            trim * u_exp[3]
        } else {
            tau_est[2]
        });
        let yaw_exp = self.yaw_exp.update(u_exp[3]);
        let du = [
            trim * u_exp[0] - thrust_est,
            trim * u_exp[1] + torque_bias[0] - tau_est[0],
            trim * u_exp[2] + torque_bias[1] - tau_est[1],
            trim * yaw_exp - yaw_est,
        ];
        let w_new: [f64; 4] = core::array::from_fn(|m| {
            let deficit: f64 = (0..4).map(|c| self.a_inv[m][c] * du[c]).sum();
            let base = trim * v_acc[m];
            if base > 1e4 {
                1.0 - deficit / base
            } else {
                1.0
            }
        });
        let w = core::array::from_fn(|m| (1.0 - gamma[m]) * w_new[m]);
        let healthy = |r: usize| (0..4).map(|c| self.a[r][c] * v_exp[c]).sum::<f64>();
        HealthEstimate {
            w,
            w_new,
            thrust_est,
            thrust_exp,
            omega_sq_exp: v_exp,
            omega_sq_cmd: v_cmd,
            deficit: [
                trim * thrust_exp - thrust_est,
                trim * healthy(1) + torque_bias[0] - tau_est[0],
                trim * healthy(2) + torque_bias[1] - tau_est[1],
            ],
            torque_residual: [du[1], du[2]],
            torque_residual_slow: core::array::from_fn(|i| self.torque_slow[i].update(du[1 + i])),
            yaw_residual: du[3],
        }
    }

    /// The roll and pitch torque residual (N·m, [`HealthEstimate::torque_residual_slow`]) that
    /// an error in motor `m`'s estimate cannot explain, by what the yaw channel says of it. An
    /// error δγ in a declared motor's loss leaves `A[c][m]·s·ω²_m·δγ` in every channel `c` —
    /// its reaction torque about yaw included — while a centre-of-mass offset leaves roll and
    /// pitch alone; so `r_c − (A[c][m]/A[yaw][m])·r_yaw` is the offset's part whatever the
    /// estimate's error, of either sign and however it changes (docs/TUNING.md, "The offset
    /// beside a declared motor"). Both sides through the same 2 Hz filter.
    pub fn offset_residual_beyond(&self, est: &HealthEstimate, m: usize) -> [f64; 2] {
        let yaw = self.a[3][m];
        if yaw.abs() < 1e-15 {
            return est.torque_residual_slow;
        }
        core::array::from_fn(|i| {
            est.torque_residual_slow[i] - self.a[1 + i][m] / yaw * est.yaw_residual
        })
    }

    /// Thrust-channel estimate of the loss of motor `m` alone (0-based), assuming the other
    /// motors healthy: `γ = (s·T_exp − T̂)/(s·k_t·ω²_exp,m)`. The thrust channel is used for the
    /// magnitude because it is free of the inertia error and of the yaw channel's noise; isolation
    /// has already said which motor it is.
    pub fn single_motor_loss(&self, est: &HealthEstimate, m: usize, trim: f64) -> f64 {
        self.loss_beyond_known(est, m, trim, &[0.0; 4])
    }

    /// Motor `m`'s loss as the thrust channel sees it beyond the losses already `known` (γ̂ of
    /// the declared motors, 0 for the others): the collective deficit that the declared motors'
    /// estimates do not explain, put on `m`. Without the known part, every motor would carry the
    /// declared motor's deficit; with it, a declared estimate a point too large (converging, or
    /// through the recovery manoeuvre) reads as an excess, and only a new loss as a loss.
    pub fn loss_beyond_known(
        &self,
        est: &HealthEstimate,
        m: usize,
        trim: f64,
        known: &[f64; 4],
    ) -> f64 {
        let base = trim * self.kt * est.omega_sq_exp[m];
        if base <= 1e-3 {
            return 0.0;
        }
        let explained: f64 = (0..4)
            .map(|j| known[j] * trim * self.kt * est.omega_sq_exp[j])
            .sum();
        (trim * est.thrust_exp - explained - est.thrust_est) / base
    }

    /// Losses of every motor in `mask` (bit i: motor i+1), estimated together. One motor: the
    /// thrust channel alone, as [`Self::single_motor_loss`]. Several: least squares over the
    /// thrust, roll and pitch deficits (each row scaled to N of one rotor, so the channels weigh
    /// alike), `deficit_c = Σ_m A[c][m]·s·ω²_exp,m·γ_m` — a thrust deficit alone cannot say how
    /// two motors share it, the torques can. Yaw is left out: its channel is 600× weaker and
    /// low-passed at 2 Hz. In steady flight the measured torques are ≈ 0 whatever the inertia
    /// error, so the torque deficit is the commanded imbalance the losses cancel. Motors outside
    /// `mask` read 0.
    pub fn losses(&self, est: &HealthEstimate, mask: MotorSet, trim: f64) -> [f64; 4] {
        let mut out = [0.0; 4];
        let mut motors = [0usize; 4];
        let mut k = 0;
        for m in 0..4 {
            if mask.contains(m) {
                motors[k] = m;
                k += 1;
            }
        }
        if k == 1 {
            out[motors[0]] = self.single_motor_loss(est, motors[0], trim);
            return out;
        }
        if k == 0 || k > 3 {
            for &m in &motors[..k] {
                out[m] = self.single_motor_loss(est, m, trim) / k.max(1) as f64;
            }
            return out;
        }
        let mut cols = [[0.0; 3]; 3];
        for (col, &m) in cols.iter_mut().zip(&motors[..k]) {
            *col = self.loss_column(est, m, trim);
        }
        if let Some(g) = self.fit(est, &cols, k) {
            for i in 0..k {
                out[motors[i]] = g[i];
            }
        }
        out
    }

    /// Motor `m`'s loss as the roll and pitch torques alone see it: the torque deficit projected
    /// on the torques a loss of `m` takes away (least squares over the two channels). A rotor
    /// that stopped takes its torques with it; a collective that falls short of a trim (the
    /// ground effect fading under a trim primed in it) or of a lagging motor model takes none.
    pub fn torque_loss(&self, est: &HealthEstimate, m: usize, trim: f64) -> f64 {
        self.torque_loss_beyond_known(est, m, trim, &[0.0; 4])
    }

    /// Motor `m`'s loss as the roll and pitch torques see it beyond the losses already `known`
    /// (γ̂ of the declared motors, 0 for the others): [`Self::torque_loss`] of the torque deficit
    /// the declared motors' estimates leave unexplained.
    pub fn torque_loss_beyond_known(
        &self,
        est: &HealthEstimate,
        m: usize,
        trim: f64,
        known: &[f64; 4],
    ) -> f64 {
        let col = self.loss_column(est, m, trim);
        let explained = self.known_deficit(est, trim, known);
        let (mut num, mut den) = (0.0, 0.0);
        for c in 1..3 {
            num += col[c] * (est.deficit[c] / self.channel_scale(c) - explained[c]);
            den += col[c] * col[c];
        }
        if den > 1e-12 { num / den } else { 0.0 }
    }

    /// What the `known` losses take from the thrust, roll and pitch channels, scaled as
    /// [`Self::loss_column`].
    fn known_deficit(&self, est: &HealthEstimate, trim: f64, known: &[f64; 4]) -> [f64; 3] {
        let mut out = [0.0; 3];
        for j in (0..4).filter(|&j| known[j] != 0.0) {
            let col = self.loss_column(est, j, trim);
            for (o, c) in out.iter_mut().zip(col) {
                *o += known[j] * c;
            }
        }
        out
    }

    /// Row scale of channel `c` (thrust, roll, pitch): N of one rotor, so the channels weigh
    /// alike.
    fn channel_scale(&self, c: usize) -> f64 {
        self.a[c][0].abs()
    }

    /// What a loss γ = 1 of motor `m` takes from the thrust, roll and pitch channels, scaled.
    fn loss_column(&self, est: &HealthEstimate, m: usize, trim: f64) -> [f64; 3] {
        core::array::from_fn(|c| self.a[c][m] * trim * est.omega_sq_exp[m] / self.channel_scale(c))
    }

    /// Least squares of the thrust, roll and pitch deficits on the first `n` columns (normal
    /// equations (JᵀJ)x = Jᵀy, n ≤ 3 unknowns); `None` if singular.
    fn fit(&self, est: &HealthEstimate, cols: &[[f64; 3]; 3], n: usize) -> Option<[f64; 3]> {
        let mut ata = [[0.0; 3]; 3];
        let mut aty = [0.0; 3];
        for c in 0..3 {
            let y = est.deficit[c] / self.channel_scale(c);
            for i in 0..n {
                aty[i] += cols[i][c] * y;
                for j in 0..n {
                    ata[i][j] += cols[i][c] * cols[j][c];
                }
            }
        }
        solve(&mut ata, &mut aty, n)
    }
}

impl HealthObserver {
    /// Losses of the motors in `mask` together with `c`, a scale common to all four motors
    /// that the trim does not yet hold (a loss of all four by the fraction c): least squares over
    /// the thrust, roll and pitch deficits. The torques say how much each declared motor lost
    /// (a scale common to all four moves no torque in balanced flight), the thrust what remains
    /// for all four — so a motor weak from take-off, declared before the trim converged, is
    /// sized right, and the trim can go on learning the common part after a declaration. With
    /// three declared motors, or two on one diagonal (whose torques cannot tell their sum from a
    /// common scale), `c` is taken as 0 and this is [`Self::losses`].
    pub fn losses_and_common(
        &self,
        est: &HealthEstimate,
        mask: MotorSet,
        trim: f64,
    ) -> ([f64; 4], f64) {
        let k = mask.len();
        if k == 0 {
            return ([0.0; 4], 0.0);
        }
        let diagonal = k == 2 && {
            let mut it = mask.iter();
            let (a, b) = (it.next().unwrap_or(0), it.next().unwrap_or(0));
            (a + 2) % 4 == b
        };
        if k >= 3 || diagonal {
            return (self.losses(est, mask, trim), 0.0);
        }
        // Columns: each declared motor's γ, then c (what all four give, scaled).
        let mut cols = [[0.0; 3]; 3];
        for (col, m) in cols.iter_mut().zip(mask.iter()) {
            *col = self.loss_column(est, m, trim);
        }
        cols[k] = core::array::from_fn(|c| {
            (0..4)
                .map(|m| self.a[c][m] * est.omega_sq_exp[m])
                .sum::<f64>()
                * trim
                / self.channel_scale(c)
        });
        let mut out = [0.0; 4];
        match self.fit(est, &cols, k + 1) {
            Some(g) => {
                for (i, m) in mask.iter().enumerate() {
                    out[m] = g[i];
                }
                (out, g[k])
            }
            None => (self.losses(est, mask, trim), 0.0),
        }
    }
}

/// Solve the `k`×`k` system in place (Gaussian elimination, partial pivoting); `None` if singular.
fn solve(a: &mut [[f64; 3]; 3], b: &mut [f64; 3], k: usize) -> Option<[f64; 3]> {
    for col in 0..k {
        let piv = (col..k).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if a[piv][col].abs() < 1e-12 {
            return None;
        }
        a.swap(col, piv);
        b.swap(col, piv);
        for row in col + 1..k {
            let f = a[row][col] / a[col][col];
            for c in col..k {
                a[row][c] -= f * a[col][c];
            }
            b[row] -= f * b[col];
        }
    }
    let mut x = [0.0; 3];
    for row in (0..k).rev() {
        let s: f64 = (row + 1..k).map(|c| a[row][c] * x[c]).sum();
        x[row] = (b[row] - s) / a[row][row];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rotor speeds that ask for a yaw torque and nothing else, while the IMU sees the vehicle
    /// still (held by its feet): the four W after `ticks`, with the yaw channel held or not.
    fn w_while_held(grounded: bool, ticks: usize) -> [f64; 4] {
        let p = VehicleParams::default();
        let a = p.effectiveness();
        let mut obs = HealthObserver::new(&p, 1e-3);
        let hover = 10_325.0_f64 * 10_325.0;
        let v: [f64; 4] = core::array::from_fn(|m| hover * (1.0 + 0.05 * a[3][m].signum()));
        let thrust: f64 = (0..4).map(|m| a[0][m] * v[m]).sum();
        let known = Known {
            gamma: [0.0; 4],
            trim: 1.0,
            torque_bias: [0.0; 2],
            grounded,
        };
        let mut est = HealthEstimate::default();
        for _ in 0..ticks {
            est = obs.update(&[0.0; 3], -thrust / p.mass_kg, &v, &v, &known);
        }
        est.w
    }

    #[test]
    fn on_the_ground_the_yaw_channel_sees_no_loss() {
        // The feet take up the rotors' yaw torque: held, the W stay at 1 ...
        let held = w_while_held(true, 2000);
        assert!(held.iter().all(|w| (w - 1.0).abs() < 1e-6), "{held:?}");
        // ... where the same zero yaw rate in the air is a yaw torque the rotors did not make.
        let free = w_while_held(false, 2000);
        assert!(free.iter().any(|w| (w - 1.0).abs() > 0.05), "{free:?}");
    }

    /// Steady hover with motor `m` `gamma` weak and a centre-of-mass offset torque `tau_o`
    /// (N·m, roll and pitch) that the rotors balance, observed with `gamma_hat` declared and no
    /// offset known: the observer's estimate once its filters have settled.
    fn hover_beside(m: usize, gamma: f64, gamma_hat: f64, tau_o: [f64; 2]) -> HealthEstimate {
        let p = VehicleParams::default();
        let (a_inv, weight) = (
            p.effectiveness_inverse(),
            p.mass_kg * shared_types::GRAVITY_MPS2,
        );
        // What each rotor must give: thrust = weight, torques cancelling the offset's, no yaw.
        let need = [weight, -tau_o[0], -tau_o[1], 0.0];
        let given: [f64; 4] = core::array::from_fn(|r| (0..4).map(|c| a_inv[r][c] * need[c]).sum());
        let mut v = given;
        v[m] /= 1.0 - gamma;
        let mut gamma_known = [0.0; 4];
        gamma_known[m] = gamma_hat;
        let known = Known {
            gamma: gamma_known,
            trim: 1.0,
            torque_bias: [0.0; 2],
            grounded: false,
        };
        let mut obs = HealthObserver::new(&p, 1e-3);
        let mut est = HealthEstimate::default();
        for _ in 0..5000 {
            est = obs.update(&[0.0; 3], -weight / p.mass_kg, &v, &v, &known);
        }
        est
    }

    #[test]
    fn the_yaw_channel_takes_a_declared_motors_error_out_of_the_offsets_residual() {
        let p = VehicleParams::default();
        let obs = HealthObserver::new(&p, 1e-3);
        // A 4.8 mm offset forward and right at hover thrust: (c_y·T, −c_x·T).
        let tau_o = [0.002 * 22.56, -0.0044 * 22.56];
        for m in 0..4 {
            for (gamma, gamma_hat) in [(0.256, 0.30), (0.256, 0.20), (0.4, 0.4)] {
                let est = hover_beside(m, gamma, gamma_hat, tau_o);
                let r = obs.offset_residual_beyond(&est, m);
                // The model lacks the offset's torque: it gives −τ_o beyond what was measured.
                for i in 0..2 {
                    assert!(
                        (r[i] + tau_o[i]).abs() < 1e-3 * tau_o[i].abs(),
                        "motor {m}, γ {gamma}, γ̂ {gamma_hat}: {r:?} against {tau_o:?}"
                    );
                }
                if gamma != gamma_hat {
                    let raw = est.torque_residual_slow;
                    let off = (0..2)
                        .map(|i| (raw[i] + tau_o[i]).abs())
                        .fold(0.0, f64::max);
                    assert!(
                        off > 0.01,
                        "the estimate's error is in the raw residual: {raw:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn two_losses_are_told_apart_by_the_torques() {
        let p = VehicleParams::default();
        let obs = HealthObserver::new(&p, 1e-3);
        let a = p.effectiveness();
        let hover = 10_325.0_f64 * 10_325.0;
        for (pair, g) in [
            ((0, 1), [0.25, 0.3]),
            ((0, 2), [0.2, 0.3]),
            ((1, 3), [0.3, 0.1]),
        ] {
            let mut gamma = [0.0; 4];
            gamma[pair.0] = g[0];
            gamma[pair.1] = g[1];
            let v = [hover; 4];
            // What the IMU sees: the wrench of the weakened rotors.
            let delivered: [f64; 4] =
                core::array::from_fn(|r| (0..4).map(|c| a[r][c] * (1.0 - gamma[c]) * v[c]).sum());
            let expected: [f64; 4] = core::array::from_fn(|r| (0..4).map(|c| a[r][c] * v[c]).sum());
            let est = HealthEstimate {
                omega_sq_exp: v,
                thrust_exp: expected[0],
                thrust_est: delivered[0],
                deficit: [
                    expected[0] - delivered[0],
                    expected[1] - delivered[1],
                    expected[2] - delivered[2],
                ],
                ..HealthEstimate::default()
            };
            let mask = MotorSet::single(pair.0).with(pair.1);
            let got = obs.losses(&est, mask, 1.0);
            for m in 0..4 {
                assert!(
                    (got[m] - gamma[m]).abs() < 1e-9,
                    "{pair:?}: {got:?} vs {gamma:?}"
                );
            }
            // The thrust channel alone would give each motor the sum.
            let single = obs.single_motor_loss(&est, pair.0, 1.0);
            assert!((single - (g[0] + g[1])).abs() < 1e-9);
        }
    }
}
