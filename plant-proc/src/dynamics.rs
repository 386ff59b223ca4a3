//! Rigid-body dynamics (thesis §2.1) in NED/FRD, integrated together with the motor lag by RK4.
//!
//! - translation, eq. 2.4–2.7: m·a = R·[0, 0, −T] + m·[0, 0, g] + F_drag (thrust along body −z);
//! - rotation, eq. 2.8–2.14: I·ω̇ = τ − ω × (I·ω) − c_ψ·r·e_z, the last term the rotors' and
//!   frame's aerodynamic yaw damping ([`YAW_DAMPING_NMS`]), which the thesis leaves out: it is
//!   nil in ordinary flight but is what bounds the spin of a vehicle that has lost yaw authority
//!   (a stuck or dead rotor), as in Mueller & D'Andrea's relaxed-hover model;
//! - attitude, eq. 2.15–2.17: q̇ = ½·Ω(ω)·q, renormalised after every step (eq. 2.16).

use crate::motors::Motors;
use crate::wind::Wind;
use nalgebra::{Matrix3, Vector3};
use shared_types::{GRAVITY_MPS2, VehicleParams};

/// Position, velocity, attitude and body rates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyState {
    /// Position, m (NED).
    pub pos: Vector3<f64>,
    /// Velocity, m/s (NED).
    pub vel: Vector3<f64>,
    /// Scalar-first unit quaternion rotating body vectors into NED.
    pub quat: [f64; 4],
    /// Body rates p, q, r, rad/s (FRD).
    pub omega: Vector3<f64>,
}

impl BodyState {
    /// At the origin, level, still.
    pub fn at_rest() -> Self {
        Self {
            pos: Vector3::zeros(),
            vel: Vector3::zeros(),
            quat: [1.0, 0.0, 0.0, 0.0],
            omega: Vector3::zeros(),
        }
    }

    /// From Euler angles (ZYX) — for tests and initial conditions.
    pub fn with_euler(mut self, roll: f64, pitch: f64, yaw: f64) -> Self {
        let (sr, cr) = (roll / 2.0).sin_cos();
        let (sp, cp) = (pitch / 2.0).sin_cos();
        let (sy, cy) = (yaw / 2.0).sin_cos();
        self.quat = [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ];
        self
    }

    /// Rotation matrix body → NED (the transpose of the thesis's eq. 2.2).
    pub fn body_to_ned(&self) -> Matrix3<f64> {
        let [w, x, y, z] = self.quat;
        Matrix3::new(
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
            2.0 * (x * y + w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - w * x),
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            1.0 - 2.0 * (x * x + y * y),
        )
    }

    /// Roll, pitch, yaw from the quaternion, eq. 2.18–2.20 (pitch argument clamped to ±1).
    pub fn euler(&self) -> [f64; 3] {
        shared_types::euler_from_quat(self.quat)
    }

    /// Quaternion norm.
    pub fn quat_norm(&self) -> f64 {
        self.quat.iter().map(|v| v * v).sum::<f64>().sqrt()
    }

    /// Renormalise the quaternion (eq. 2.16).
    pub fn normalise(&mut self) {
        let n = self.quat_norm();
        if n > 0.0 {
            for v in &mut self.quat {
                *v /= n;
            }
        }
    }
}

/// Inputs held constant over one step.
#[derive(Debug, Clone, Copy)]
pub struct Inputs {
    /// Commanded motor speed, RPM.
    pub rpm_cmd: [f64; 4],
    /// Thrust effectiveness W_i.
    pub health_w: [f64; 4],
    /// Motors stuck at a speed, RPM (their lag is bypassed).
    pub stuck_rpm: [Option<f64>; 4],
}

/// Linear aerodynamic yaw damping, N·m·s/rad: the value Mueller & D'Andrea identified for their
/// (smaller) quadrotor, "Stability and control of a quadrocopter despite the complete loss of one,
/// two, or three propellers" (ICRA 2014), γ = 2.75·10⁻³ — a conservative choice for a 2.3 kg frame
/// with larger propellers. Negligible at the yaw rates of normal flight (1 rad/s → 2.75 mN·m).
pub const YAW_DAMPING_NMS: f64 = 2.75e-3;

/// Derivative of the body state plus motor speeds.
#[derive(Debug, Clone, Copy)]
struct Deriv {
    vel: Vector3<f64>,
    acc: Vector3<f64>,
    qdot: [f64; 4],
    omega_dot: Vector3<f64>,
    rpm_dot: [f64; 4],
}

/// The equations of motion with their parameters.
pub struct Model<'a> {
    /// True vehicle parameters.
    pub params: &'a VehicleParams,
    /// Wind field.
    pub wind: &'a Wind,
    /// Integrate the motor lag (false: speeds are set directly, open-loop mode).
    pub motor_lag: bool,
    /// Ground effect and centre of mass offset.
    pub effects: &'a crate::effects::PlantEffects,
}

impl Model<'_> {
    fn deriv(&self, s: &BodyState, rpm: &[f64; 4], u: &Inputs, t: f64) -> Deriv {
        let p = self.params;
        let mut wrench = Motors::wrench(p, rpm, &u.health_w);
        let gain = self.effects.ground_gain(-s.pos.z);
        if gain != 1.0 {
            wrench *= gain;
        }
        let r = s.body_to_ned();
        let air = self.wind.velocity_ned(t) + self.effects.turbulence_ned();
        let (rotor_force, rotor_moment) = self
            .effects
            .rotor_aero(wrench[0], &(r.transpose() * (s.vel - air)));
        let thrust_ned = r * (Vector3::new(0.0, 0.0, -wrench[0]) + rotor_force);
        let drag = crate::wind::drag(p, &(air - s.vel));
        let acc = (thrust_ned + drag) / p.mass_kg + Vector3::new(0.0, 0.0, GRAVITY_MPS2);

        let i = Vector3::from(p.inertia_kgm2);
        let w = s.omega;
        let mut tau = Vector3::new(wrench[1], wrench[2], wrench[3]) + rotor_moment;
        let c = self.effects.com_offset();
        if c != Vector3::zeros() {
            // The thrust acts at the rotors, which sit off the centre of mass by −c: the torque
            // about it gains −c × F, F = (0, 0, −T) in the body frame.
            tau += -c.cross(&Vector3::new(0.0, 0.0, -wrench[0]));
        }
        // eq. 2.12–2.14
        let omega_dot = Vector3::new(
            (tau.x - (i.z - i.y) * w.y * w.z) / i.x,
            (tau.y - (i.x - i.z) * w.x * w.z) / i.y,
            (tau.z - (i.y - i.x) * w.x * w.y - YAW_DAMPING_NMS * w.z) / i.z,
        );
        // eq. 2.17
        let [q0, q1, q2, q3] = s.quat;
        let (pp, qq, rr) = (w.x, w.y, w.z);
        let qdot = [
            0.5 * (-pp * q1 - qq * q2 - rr * q3),
            0.5 * (pp * q0 + rr * q2 - qq * q3),
            0.5 * (qq * q0 - rr * q1 + pp * q3),
            0.5 * (rr * q0 + qq * q1 - pp * q2),
        ];
        let rpm_dot = core::array::from_fn(|m| {
            if !self.motor_lag || u.stuck_rpm[m].is_some() {
                0.0
            } else {
                Motors::rate(p, rpm[m], u.rpm_cmd[m])
            }
        });
        Deriv {
            vel: s.vel,
            acc,
            qdot,
            omega_dot,
            rpm_dot,
        }
    }

    /// One classical RK4 step of length `h` from time `t`; updates `motors` and returns the new body state.
    pub fn rk4(&self, s: &BodyState, motors: &mut Motors, u: &Inputs, t: f64, h: f64) -> BodyState {
        let mut rpm0 = motors.rpm;
        for (m, r) in rpm0.iter_mut().enumerate() {
            if let Some(stuck) = u.stuck_rpm[m] {
                *r = stuck;
            }
        }
        let add = |s: &BodyState, rpm: &[f64; 4], d: &Deriv, k: f64| -> (BodyState, [f64; 4]) {
            (
                BodyState {
                    pos: s.pos + d.vel * k,
                    vel: s.vel + d.acc * k,
                    quat: core::array::from_fn(|i| s.quat[i] + d.qdot[i] * k),
                    omega: s.omega + d.omega_dot * k,
                },
                core::array::from_fn(|i| rpm[i] + d.rpm_dot[i] * k),
            )
        };
        let k1 = self.deriv(s, &rpm0, u, t);
        let (s2, r2) = add(s, &rpm0, &k1, h / 2.0);
        let k2 = self.deriv(&s2, &r2, u, t + h / 2.0);
        let (s3, r3) = add(s, &rpm0, &k2, h / 2.0);
        let k3 = self.deriv(&s3, &r3, u, t + h / 2.0);
        let (s4, r4) = add(s, &rpm0, &k3, h);
        let k4 = self.deriv(&s4, &r4, u, t + h);
        let w = h / 6.0;
        let comb = |a: f64, b: f64, c: f64, d: f64| w * (a + 2.0 * b + 2.0 * c + d);
        let next = BodyState {
            pos: s.pos + (k1.vel + 2.0 * k2.vel + 2.0 * k3.vel + k4.vel) * w,
            vel: s.vel + (k1.acc + 2.0 * k2.acc + 2.0 * k3.acc + k4.acc) * w,
            quat: core::array::from_fn(|i| {
                s.quat[i] + comb(k1.qdot[i], k2.qdot[i], k3.qdot[i], k4.qdot[i])
            }),
            omega: s.omega
                + (k1.omega_dot + 2.0 * k2.omega_dot + 2.0 * k3.omega_dot + k4.omega_dot) * w,
        };
        motors.rpm = core::array::from_fn(|i| {
            rpm0[i] + comb(k1.rpm_dot[i], k2.rpm_dot[i], k3.rpm_dot[i], k4.rpm_dot[i])
        });
        let _ = r4;
        next
    }
}
