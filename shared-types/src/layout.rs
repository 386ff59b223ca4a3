//! The byte layout of every sample, for programs in other languages (C, Python ctypes, ...).
//!
//! Offsets are computed by the compiler (`offset_of!`), so this table cannot drift from the
//! structs; `docs/LAYOUT.md` is this table rendered by [`render_markdown`], and a test keeps the
//! two equal. All integers and floats are little-endian on the supported targets (x86_64, aarch64),
//! `f64` is IEEE-754 binary64, arrays are packed without padding.

use crate::samples::*;
use core::mem::{offset_of, size_of};

/// One field of a sample.
#[derive(Debug, Clone, Copy)]
pub struct Field {
    /// Field name as in the Rust struct.
    pub name: &'static str,
    /// C-like type: `u8`, `u16`, `u32`, `u64`, `f64`, optionally `[N]`.
    pub ty: &'static str,
    /// Size in bytes.
    pub size: usize,
    /// Byte offset from the start of the sample.
    pub offset: usize,
    /// Unit and meaning.
    pub doc: &'static str,
}

/// One sample type.
#[derive(Debug, Clone, Copy)]
pub struct Layout {
    /// iceoryx2 type name (what `#[type_name]` declares).
    pub type_name: &'static str,
    /// Total size in bytes.
    pub size: usize,
    /// Fields in offset order.
    pub fields: &'static [Field],
}

macro_rules! f {
    ($s:ty, $name:ident, $ty:literal, $doc:literal) => {
        Field {
            name: stringify!($name),
            ty: $ty,
            size: size_of_field::<$s, _>(|s: &$s| &s.$name),
            offset: offset_of!($s, $name),
            doc: $doc,
        }
    };
}

const fn size_of_field<S, T>(_: fn(&S) -> &T) -> usize {
    size_of::<T>()
}

/// Every sample's layout, in the order of docs/ARCHITECTURE.md §1.
pub const LAYOUTS: &[Layout] = &[
    Layout {
        type_name: "quadfdi::SensorSample",
        size: size_of::<SensorSample>(),
        fields: &[
            f!(SensorSample, tick, "u64", "tick k (t_k = k·1 ms)"),
            f!(
                SensorSample,
                stamp_ns,
                "u64",
                "CLOCK_MONOTONIC at publish, ns"
            ),
            f!(
                SensorSample,
                cmd_tick,
                "u64",
                "tick of the command applied over [t_k−1, t_k]; 2^64−1 none"
            ),
            f!(
                SensorSample,
                layout_version,
                "u32",
                "layout version (the number in the heading)"
            ),
            f!(
                SensorSample,
                flags,
                "u32",
                "bit 0: injected glitch, bit 1: last sample of the run"
            ),
            f!(
                SensorSample,
                cmd_received_ns,
                "u64",
                "CLOCK_MONOTONIC when the plant received command cmd_tick, ns"
            ),
            f!(
                SensorSample,
                gyro_radps,
                "f64[3]",
                "body rates p q r, rad/s, FRD"
            ),
            f!(
                SensorSample,
                accel_mps2,
                "f64[3]",
                "specific force, m/s², FRD ([0,0,−g] at rest)"
            ),
            f!(
                SensorSample,
                euler_rad,
                "f64[3]",
                "roll pitch yaw, rad (ZYX)"
            ),
            f!(SensorSample, pos_ned_m, "f64[3]", "position, m, NED"),
            f!(SensorSample, vel_ned_mps, "f64[3]", "velocity, m/s, NED"),
        ],
    },
    Layout {
        type_name: "quadfdi::CommandSample",
        size: size_of::<CommandSample>(),
        fields: &[
            f!(
                CommandSample,
                tick,
                "u64",
                "tick k of the sensor sample answered"
            ),
            f!(
                CommandSample,
                stamp_ns,
                "u64",
                "CLOCK_MONOTONIC at publish, ns"
            ),
            f!(
                CommandSample,
                sensor_stamp_ns,
                "u64",
                "stamp_ns of the sensor sample answered"
            ),
            f!(
                CommandSample,
                health_tick,
                "u64",
                "tick of the health sample used; 2^64−1 none"
            ),
            f!(
                CommandSample,
                layout_version,
                "u32",
                "layout version (the number in the heading)"
            ),
            f!(
                CommandSample,
                mode,
                "u8",
                "flight mode 0 disarmed 1 takeoff 2 mission 3 hold 4 land 5 failsafe"
            ),
            f!(
                CommandSample,
                fault_tolerant,
                "u8",
                "1: eq. 4.27 allocation active, 2: relaxed hover (a rotor lost)"
            ),
            f!(CommandSample, saturated, "u8", "1: allocation saturated"),
            f!(
                CommandSample,
                motor_stop,
                "u8",
                "motors stopped (ESC disarmed output), bit i = motor i + 1"
            ),
            f!(CommandSample, throttle, "u8[4]", "throttle per motor 0–100"),
            f!(
                CommandSample,
                rejected,
                "u32",
                "samples the controller rejected so far"
            ),
            f!(
                CommandSample,
                rpm_cmd,
                "f64[4]",
                "motor speed the throttle commands, RPM"
            ),
            f!(
                CommandSample,
                u_cmd,
                "f64[4]",
                "T N, τφ τθ τψ N·m after saturation"
            ),
            f!(
                CommandSample,
                pos_ref_ned_m,
                "f64[3]",
                "position reference, m, NED"
            ),
            f!(CommandSample, yaw_ref_rad, "f64", "yaw reference, rad"),
            f!(
                CommandSample,
                att_ref_rad,
                "f64[3]",
                "inner-loop attitude reference roll pitch yaw, rad"
            ),
        ],
    },
    Layout {
        type_name: "quadfdi::HealthSample",
        size: size_of::<HealthSample>(),
        fields: &[
            f!(
                HealthSample,
                tick,
                "u64",
                "tick k of the sensor sample answered"
            ),
            f!(
                HealthSample,
                stamp_ns,
                "u64",
                "CLOCK_MONOTONIC at publish, ns"
            ),
            f!(
                HealthSample,
                sensor_stamp_ns,
                "u64",
                "stamp_ns of the sensor sample answered"
            ),
            f!(
                HealthSample,
                cmd_tick,
                "u64",
                "tick of the command that drove the observer; 2^64−1 none"
            ),
            f!(
                HealthSample,
                layout_version,
                "u32",
                "layout version (the number in the heading)"
            ),
            f!(
                HealthSample,
                fault_mask,
                "u8",
                "bit i: motor i+1 declared faulty"
            ),
            f!(
                HealthSample,
                isolated_motor,
                "u8",
                "motor 1–4 of the latest declaration, 0 none"
            ),
            f!(
                HealthSample,
                phase,
                "u8",
                "0 learning 1 settling 2 monitoring 3 fast-estimate 4 slow-estimate"
            ),
            f!(
                HealthSample,
                kind,
                "u8",
                "fault kind, 2 bits per declared motor (bits 2i..2i+1 motor i+1): 0 loss of effectiveness 1 total 2 stuck 3 intermittent"
            ),
            f!(
                HealthSample,
                residual_rad,
                "f64[3]",
                "Thau attitude residuals roll pitch yaw, rad"
            ),
            f!(
                HealthSample,
                residual_radps,
                "f64[3]",
                "Thau rate residuals p q r (filtered), rad/s"
            ),
            f!(
                HealthSample,
                threshold_rad,
                "f64[3]",
                "adaptive thresholds of residual_rad, rad"
            ),
            f!(
                HealthSample,
                threshold_radps,
                "f64[3]",
                "adaptive thresholds of residual_radps, rad/s"
            ),
            f!(
                HealthSample,
                health_w,
                "f64[4]",
                "thrust effectiveness W per motor"
            ),
            f!(
                HealthSample,
                health_delta,
                "f64",
                "health threshold δ_w (suspect below 1−δ_w)"
            ),
            f!(
                HealthSample,
                gamma,
                "f64[4]",
                "estimated magnitude γ̂ = 1−W per motor"
            ),
            f!(
                HealthSample,
                rejected,
                "u32",
                "sensor samples rejected so far"
            ),
            f!(
                HealthSample,
                stuck_rpm,
                "f32",
                "delivered speed of the motor classified stuck, effective RPM, 0 none"
            ),
        ],
    },
    Layout {
        type_name: "quadfdi::TruthSample",
        size: size_of::<TruthSample>(),
        fields: &[
            f!(TruthSample, tick, "u64", "tick k"),
            f!(
                TruthSample,
                stamp_ns,
                "u64",
                "CLOCK_MONOTONIC at publish, ns"
            ),
            f!(
                TruthSample,
                layout_version,
                "u32",
                "layout version (the number in the heading)"
            ),
            f!(TruthSample, on_ground, "u8", "1: resting on the ground"),
            f!(TruthSample, crashed, "u8", "1: crashed (latched)"),
            f!(TruthSample, _pad, "u16", "reserved"),
            f!(TruthSample, pos_ned_m, "f64[3]", "position, m, NED"),
            f!(TruthSample, vel_ned_mps, "f64[3]", "velocity, m/s, NED"),
            f!(
                TruthSample,
                quat,
                "f64[4]",
                "attitude quaternion q0 q1 q2 q3, body → NED"
            ),
            f!(TruthSample, omega_radps, "f64[3]", "body rates, rad/s, FRD"),
            f!(TruthSample, rpm, "f64[4]", "actual motor speeds, RPM"),
            f!(
                TruthSample,
                health_w,
                "f64[4]",
                "injected thrust effectiveness W"
            ),
            f!(
                TruthSample,
                wind_ned_mps,
                "f64[3]",
                "wind velocity, m/s, NED"
            ),
            f!(
                TruthSample,
                cmd_deadline_misses,
                "u32",
                "ticks stepped without a fresh command"
            ),
            f!(
                TruthSample,
                cmd_rejected,
                "u32",
                "commands the plant rejected"
            ),
        ],
    },
];

/// `docs/LAYOUT.md`, generated from [`LAYOUTS`].
pub fn render_markdown() -> String {
    let mut s = format!(
        "# Sample layouts\n\nGenerated from `shared-types/src/layout.rs` (offsets computed by the compiler); \
         a test keeps this file equal to it. Little-endian, `f64` is IEEE-754 binary64, no padding \
         beyond the fields listed. Layout version {}.\n",
        crate::samples::LAYOUT_VERSION
    );
    for l in LAYOUTS {
        s.push_str(&format!("\n## {} ({} bytes)\n\n| offset | field | type | unit / meaning |\n|---:|---|---|---|\n", l.type_name, l.size));
        for f in l.fields {
            s.push_str(&format!(
                "| {} | `{}` | {} | {} |\n",
                f.offset, f.name, f.ty, f.doc
            ));
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_tile_each_sample_without_gaps() {
        for l in LAYOUTS {
            let mut at = 0;
            for f in l.fields {
                assert_eq!(
                    f.offset, at,
                    "{}.{} starts at {} not {at}",
                    l.type_name, f.name, f.offset
                );
                at += f.size;
            }
            assert_eq!(
                at, l.size,
                "{} fields cover {at} of {} bytes",
                l.type_name, l.size
            );
        }
    }

    #[test]
    fn docs_layout_md_is_current() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/LAYOUT.md");
        let on_disk = std::fs::read_to_string(path).unwrap_or_default();
        if on_disk != render_markdown() {
            if std::env::var_os("QUADFDI_WRITE_LAYOUT").is_some() {
                std::fs::write(path, render_markdown()).expect("write docs/LAYOUT.md");
            } else {
                panic!(
                    "docs/LAYOUT.md is out of date: run QUADFDI_WRITE_LAYOUT=1 cargo test -p shared-types"
                );
            }
        }
    }
}
