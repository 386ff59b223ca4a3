//! Little-endian encoding of the samples, field by field in layout order — the same bytes as the
//! `#[repr(C)]` structs on little-endian hosts (docs/LAYOUT.md), produced without `unsafe`.
//! Used to record streams to files and to compare them.

use crate::samples::{CommandSample, HealthSample, SensorSample, TruthSample};

/// A value that writes itself little-endian.
pub trait Le {
    /// Append the bytes.
    fn put(&self, out: &mut Vec<u8>);
}

macro_rules! le_prim {
    ($($t:ty),*) => {$(
        impl Le for $t {
            fn put(&self, out: &mut Vec<u8>) {
                out.extend_from_slice(&self.to_le_bytes());
            }
        }
    )*};
}
le_prim!(u8, u16, u32, u64, f32, f64);

impl<T: Le, const N: usize> Le for [T; N] {
    fn put(&self, out: &mut Vec<u8>) {
        for x in self {
            x.put(out);
        }
    }
}

macro_rules! le_struct {
    ($t:ty { $($f:ident),* $(,)? }) => {
        impl Le for $t {
            fn put(&self, out: &mut Vec<u8>) {
                $(self.$f.put(out);)*
            }
        }
    };
}

le_struct!(SensorSample {
    tick,
    stamp_ns,
    cmd_tick,
    layout_version,
    flags,
    cmd_received_ns,
    gyro_radps,
    accel_mps2,
    euler_rad,
    pos_ned_m,
    vel_ned_mps
});
le_struct!(CommandSample {
    tick,
    stamp_ns,
    sensor_stamp_ns,
    health_tick,
    layout_version,
    mode,
    fault_tolerant,
    saturated,
    motor_stop,
    throttle,
    rejected,
    rpm_cmd,
    u_cmd,
    pos_ref_ned_m,
    yaw_ref_rad,
    att_ref_rad
});
le_struct!(HealthSample {
    tick,
    stamp_ns,
    sensor_stamp_ns,
    cmd_tick,
    layout_version,
    fault_mask,
    isolated_motor,
    phase,
    kind,
    residual_rad,
    residual_radps,
    threshold_rad,
    threshold_radps,
    health_w,
    health_delta,
    gamma,
    rejected,
    stuck_rpm
});
le_struct!(TruthSample {
    tick,
    stamp_ns,
    layout_version,
    on_ground,
    crashed,
    _pad,
    pos_ned_m,
    vel_ned_mps,
    quat,
    omega_radps,
    rpm,
    health_w,
    wind_ned_mps,
    cmd_deadline_misses,
    cmd_rejected
});

/// Encode many samples back to back.
pub fn encode_all<T: Le>(v: &[T]) -> Vec<u8> {
    let mut out = Vec::with_capacity(v.len() * 256);
    for x in v {
        x.put(&mut out);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn encodings_have_the_struct_sizes() {
        let mut v = Vec::new();
        SensorSample::zeroed().put(&mut v);
        assert_eq!(v.len(), core::mem::size_of::<SensorSample>());
        v.clear();
        CommandSample::zeroed().put(&mut v);
        assert_eq!(v.len(), core::mem::size_of::<CommandSample>());
        v.clear();
        HealthSample::zeroed().put(&mut v);
        assert_eq!(v.len(), core::mem::size_of::<HealthSample>());
        v.clear();
        TruthSample::zeroed().put(&mut v);
        assert_eq!(v.len(), core::mem::size_of::<TruthSample>());
    }
}
