//! Control allocation (thesis §3.3, §4.6): desired `[T, τφ, τθ, τψ]` → squared motor speeds.
//!
//! `A` of eq. 2.22 is square and invertible for the X layout, so the pseudo-inverse of eq. 3.8 is
//! `A⁻¹`. The allocation works in *effective* squared speed `v_i = W_i·ω_i²`, which is what
//! produces force (eq. 2.23), and divides by `W_i` at the end: that is eq. 4.27,
//! `ω² = W⁻¹·A⁻¹·u_d`.
//!
//! **Health matrix.** Eq. 4.26 writes `W = diag((1 − γ_i)²)` because the thesis's γ is a loss of
//! *speed ratio* (eq. 4.22 compares ω, not ω²). quadfdi's γ is the fraction of *thrust* lost
//! (docs/ARCHITECTURE.md §2), so the same matrix is `diag(1 − γ_i)`; both say "a motor with 80 % thrust
//! effectiveness must be given 1/0.8 of the ω²".
//!
//! **Saturation with priorities.** Each motor's effective speed is bounded by
//! `[W_i·ω_min², W_i·ω_max²]` (throttle 0 and 100). Roll and pitch come first: if their
//! differential alone does not fit, it is scaled down uniformly and yaw is dropped. Then the
//! collective is moved as little as possible so roll and pitch fit. Yaw, last, gets the largest
//! fraction of its demand that still fits.

use shared_types::VehicleParams;
use shared_types::num::clamp;

/// Lowest thrust effectiveness the allocation will compensate; below it a motor is treated as
/// this weak (a dead rotor needs a different control law, not a larger division).
pub const MIN_EFFECTIVENESS: f64 = 0.1;

/// The effectiveness an allocation divides by: clamped to [`MIN_EFFECTIVENESS`, 1], and 1 (trust
/// the motor) when the estimate is not a number.
pub fn usable_effectiveness(w: f64) -> f64 {
    if w.is_finite() {
        w.clamp(MIN_EFFECTIVENESS, 1.0)
    } else {
        1.0
    }
}

/// Result of one allocation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Allocation {
    /// Squared motor speed to command, RPM².
    pub omega_sq: [f64; 4],
    /// Wrench the allocation expects to produce `[T, τφ, τθ, τψ]` (after saturation).
    pub achieved: [f64; 4],
    /// Roll/pitch scaled down, collective moved or yaw cut.
    pub saturated: bool,
}

/// Allocator for one vehicle model.
#[derive(Debug, Clone, Copy)]
pub struct Allocator {
    a: [[f64; 4]; 4],
    a_inv: [[f64; 4]; 4],
    omega_sq_min: f64,
    omega_sq_max: f64,
}

fn mat_vec(m: &[[f64; 4]; 4], v: &[f64; 4]) -> [f64; 4] {
    core::array::from_fn(|r| (0..4).map(|c| m[r][c] * v[c]).sum())
}

impl Allocator {
    /// Allocator for the autopilot's model `p`.
    pub fn new(p: &VehicleParams) -> Self {
        let (lo, hi) = (p.rpm_from_throttle(0), p.rpm_from_throttle(100));
        Self {
            a: p.effectiveness(),
            a_inv: p.effectiveness_inverse(),
            omega_sq_min: lo * lo,
            omega_sq_max: hi * hi,
        }
    }

    /// Allocate `u_d` to motors of thrust effectiveness `w` (1 = healthy; eq. 4.26–4.27).
    pub fn allocate(&self, u_d: &[f64; 4], w: &[f64; 4]) -> Allocation {
        let w = w.map(usable_effectiveness);
        let lo: [f64; 4] = core::array::from_fn(|i| w[i] * self.omega_sq_min);
        let hi: [f64; 4] = core::array::from_fn(|i| w[i] * self.omega_sq_max);
        let c_des = mat_vec(&self.a_inv, &[u_d[0], 0.0, 0.0, 0.0])[0];
        let mut rp = mat_vec(&self.a_inv, &[0.0, u_d[1], u_d[2], 0.0]);
        let yaw = mat_vec(&self.a_inv, &[0.0, 0.0, 0.0, u_d[3]]);
        let mut saturated = false;

        // Collective interval in which roll/pitch fit.
        let window = |rp: &[f64; 4]| {
            let cmin = (0..4).map(|i| lo[i] - rp[i]).fold(f64::MIN, f64::max);
            let cmax = (0..4).map(|i| hi[i] - rp[i]).fold(f64::MAX, f64::min);
            (cmin, cmax)
        };
        let (mut cmin, mut cmax) = window(&rp);
        if cmin > cmax {
            // Scale roll/pitch down until a collective exists (bisection, 20 steps, no allocation).
            let full = rp;
            let (mut ok, mut bad) = (0.0, 1.0);
            for _ in 0..20 {
                let s = 0.5 * (ok + bad);
                let (a, b) = window(&full.map(|x| x * s));
                if a <= b { ok = s } else { bad = s }
            }
            rp = full.map(|x| x * ok);
            (cmin, cmax) = window(&rp);
            saturated = true;
        }
        let c = clamp(c_des, cmin, cmax.max(cmin));
        if c != c_des {
            saturated = true;
        }
        // Largest yaw fraction that fits.
        let mut sy: f64 = 1.0;
        for i in 0..4 {
            let base = c + rp[i];
            if yaw[i] > 0.0 {
                sy = sy.min((hi[i] - base) / yaw[i]);
            } else if yaw[i] < 0.0 {
                sy = sy.min((lo[i] - base) / yaw[i]);
            }
        }
        let sy = sy.clamp(0.0, 1.0);
        if sy < 1.0 {
            saturated = true;
        }
        let v: [f64; 4] = core::array::from_fn(|i| clamp(c + rp[i] + sy * yaw[i], lo[i], hi[i]));
        let achieved = mat_vec(&self.a, &v);
        Allocation {
            omega_sq: core::array::from_fn(|i| v[i] / w[i]),
            achieved,
            saturated,
        }
    }

    /// Allocation with motor `j` (0-based) stuck at effective squared speed `v_j`: the other
    /// three produce the collective and the roll and pitch torques (3 equations, 3 unknowns);
    /// yaw is given up — whatever the four rotors' drag torques add to is what the vehicle gets
    /// (the reduced-attitude mode; the controller stops steering the heading). If the solution
    /// leaves a motor's bounds, roll and pitch are scaled down (bisection) before the collective
    /// is given up; the stuck motor is commanded its own speed so nothing jumps if it frees.
    pub fn allocate_stuck(&self, u_d: &[f64; 4], w: &[f64; 4], j: usize, v_j: f64) -> Allocation {
        let w = w.map(usable_effectiveness);
        let free: [usize; 3] = match j {
            0 => [1, 2, 3],
            1 => [0, 2, 3],
            2 => [0, 1, 3],
            _ => [0, 1, 2],
        };
        let solve_for = |u: &[f64; 3]| -> [f64; 4] {
            // Cramer's rule on the 3×3 system of the free motors.
            let m: [[f64; 3]; 3] =
                core::array::from_fn(|r| core::array::from_fn(|c| self.a[r][free[c]]));
            let rhs: [f64; 3] = core::array::from_fn(|r| u[r] - self.a[r][j] * v_j);
            let det = |m: &[[f64; 3]; 3]| {
                m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
                    - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
                    + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
            };
            let d = det(&m);
            let mut v = [0.0; 4];
            v[j] = v_j;
            for (k, &motor) in free.iter().enumerate() {
                let mut mk = m;
                for r in 0..3 {
                    mk[r][k] = rhs[r];
                }
                v[motor] = det(&mk) / d;
            }
            v
        };
        let fits = |v: &[f64; 4]| {
            free.iter().all(|&i| {
                v[i] >= w[i] * self.omega_sq_min - 1.0 && v[i] <= w[i] * self.omega_sq_max + 1.0
            })
        };
        let mut saturated = false;
        let mut v = solve_for(&[u_d[0], u_d[1], u_d[2]]);
        if !fits(&v) {
            saturated = true;
            let (mut ok, mut bad) = (0.0, 1.0);
            for _ in 0..20 {
                let s = 0.5 * (ok + bad);
                if fits(&solve_for(&[u_d[0], s * u_d[1], s * u_d[2]])) {
                    ok = s
                } else {
                    bad = s
                }
            }
            v = solve_for(&[u_d[0], ok * u_d[1], ok * u_d[2]]);
        }
        for &i in &free {
            v[i] = clamp(v[i], w[i] * self.omega_sq_min, w[i] * self.omega_sq_max);
        }
        let achieved = mat_vec(&self.a, &v);
        Allocation {
            omega_sq: core::array::from_fn(|i| if i == j { v_j } else { v[i] / w[i] }),
            achieved,
            saturated,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn alloc() -> (Allocator, VehicleParams) {
        let p = VehicleParams::default();
        (Allocator::new(&p), p)
    }

    #[test]
    fn unsaturated_allocation_reproduces_the_demand() {
        let (al, p) = alloc();
        let u = [22.0, 0.05, -0.03, 0.002];
        let r = al.allocate(&u, &[1.0; 4]);
        assert!(!r.saturated);
        let back = Allocator::new(&p).a;
        let got = mat_vec(&back, &r.omega_sq);
        for i in 0..4 {
            assert!((got[i] - u[i]).abs() < 1e-9, "{got:?} vs {u:?}");
        }
    }

    #[test]
    fn a_weak_motor_is_given_one_over_w_of_the_squared_speed() {
        let (al, _) = alloc();
        let u = [22.0, 0.0, 0.0, 0.0];
        let healthy = al.allocate(&u, &[1.0; 4]);
        let faulty = al.allocate(&u, &[0.8, 1.0, 1.0, 1.0]);
        assert!((faulty.omega_sq[0] / healthy.omega_sq[0] - 1.25).abs() < 1e-12);
        assert_eq!(faulty.omega_sq[1], healthy.omega_sq[1]);
        assert_eq!(faulty.achieved, healthy.achieved);
    }

    #[test]
    fn roll_and_pitch_keep_priority_over_yaw_and_collective() {
        let (al, _) = alloc();
        // A huge yaw demand next to a moderate roll demand: roll is kept, yaw is cut.
        let u = [40.0, 0.3, 0.0, 2.0];
        let r = al.allocate(&u, &[1.0; 4]);
        assert!(r.saturated);
        assert!(
            (r.achieved[1] - 0.3).abs() < 1e-9,
            "roll kept: {:?}",
            r.achieved
        );
        assert!(r.achieved[3] < 2.0 && r.achieved[3] >= 0.0);
        // Full collective plus roll: collective gives way.
        let u = [115.0, 0.5, 0.0, 0.0];
        let r = al.allocate(&u, &[1.0; 4]);
        assert!(r.saturated && r.achieved[0] < 115.0);
        assert!(
            (r.achieved[1] - 0.5).abs() < 1e-9,
            "roll kept at full collective: {:?}",
            r.achieved
        );
    }
}
