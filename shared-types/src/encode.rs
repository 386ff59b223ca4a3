//! Two encodings of the samples, both generated from one field list per sample (layout order):
//!
//! - [`Le`]: little-endian, field by field — the same bytes as the `#[repr(C)]` structs on
//!   little-endian hosts (docs/LAYOUT.md), produced without `unsafe`. Used to record streams to
//!   files and to compare them.
//! - [`Json`]: one JSON object per sample with the fields' own names, and its JSON Schema, for
//!   viewers that decode JSON without plugins (the run's `run.mcap`, docs/MCAP.md). Numbers are
//!   written at f32 precision (≤ 9 significant digits: a viewer's precision, and less than half
//!   the text of full f64 digits, which are noise to a compressor; the binary recordings are the
//!   exact samples). Non-finite numbers (a rejected sample) are written `null`; 64-bit integers
//!   are written exactly, though JavaScript viewers read those above 2^53 (only
//!   [`crate::samples::NO_TICK`]) approximately.

use crate::samples::{CommandSample, HealthSample, SensorSample, TruthSample};
use std::fmt::Write as _;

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

/// A value that writes itself as JSON, and the JSON Schema of its type.
pub trait Json {
    /// Append the JSON text of the value.
    fn json(&self, out: &mut String);
    /// Append the JSON Schema of the type.
    fn schema(out: &mut String);
}

macro_rules! json_int {
    ($($t:ty),*) => {$(
        impl Json for $t {
            fn json(&self, out: &mut String) {
                let _ = write!(out, "{self}");
            }
            fn schema(out: &mut String) {
                out.push_str(r#"{"type":"integer"}"#);
            }
        }
    )*};
}
json_int!(u8, u16, u32, u64);

macro_rules! json_float {
    ($($t:ty),*) => {$(
        impl Json for $t {
            /// At f32 precision: the shortest text that reads back as the same f32.
            fn json(&self, out: &mut String) {
                if self.is_finite() {
                    let _ = write!(out, "{}", *self as f32);
                } else {
                    out.push_str("null");
                }
            }
            fn schema(out: &mut String) {
                out.push_str(r#"{"type":["number","null"]}"#);
            }
        }
    )*};
}
json_float!(f32, f64);

impl<T: Json, const N: usize> Json for [T; N] {
    fn json(&self, out: &mut String) {
        out.push('[');
        for (i, x) in self.iter().enumerate() {
            if i > 0 {
                out.push(',');
            }
            x.json(out);
        }
        out.push(']');
    }
    fn schema(out: &mut String) {
        out.push_str(r#"{"type":"array","items":"#);
        T::schema(out);
        let _ = write!(out, r#","minItems":{N},"maxItems":{N}}}"#);
    }
}

/// `Le` and `Json` for a sample, from its field list in layout order.
macro_rules! encode_struct {
    ($t:ident { $($f:ident),* $(,)? }) => {
        impl Le for $t {
            fn put(&self, out: &mut Vec<u8>) {
                $(self.$f.put(out);)*
            }
        }
        impl Json for $t {
            fn json(&self, out: &mut String) {
                let mut sep = '{';
                $(
                    out.push(sep);
                    sep = ',';
                    out.push_str(concat!("\"", stringify!($f), "\":"));
                    self.$f.json(out);
                )*
                let _ = sep;
                out.push('}');
            }
            fn schema(out: &mut String) {
                out.push_str(concat!(r#"{"title":"quadfdi."#, stringify!($t),
                    r#"","type":"object","properties":"#));
                let mut sep = '{';
                $(
                    out.push(sep);
                    sep = ',';
                    out.push_str(concat!("\"", stringify!($f), "\":"));
                    schema_of(&$t::zeroed().$f, out);
                )*
                let _ = sep;
                out.push_str("}}");
            }
        }
    };
}

/// The schema of a field, found from its value's type (the macro names fields, not types).
fn schema_of<T: Json>(_: &T, out: &mut String) {
    T::schema(out);
}

encode_struct!(SensorSample {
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
encode_struct!(CommandSample {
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
encode_struct!(HealthSample {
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
encode_struct!(TruthSample {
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

    /// Every key of the JSON text is a property of the schema with the value's JSON type, and
    /// a non-finite number becomes `null`.
    fn json_matches_schema<T: Json>(v: &T, keys: usize) -> serde_json::Value {
        let (mut text, mut schema) = (String::new(), String::new());
        v.json(&mut text);
        T::schema(&mut schema);
        let value: serde_json::Value = serde_json::from_str(&text).expect("the JSON parses");
        let schema: serde_json::Value = serde_json::from_str(&schema).expect("the schema parses");
        let obj = value.as_object().expect("an object");
        let props = schema["properties"].as_object().expect("properties");
        assert_eq!(obj.len(), keys);
        assert_eq!(props.len(), keys);
        for (k, x) in obj {
            let ty = &props[k]["type"];
            let ok = match x {
                serde_json::Value::Array(a) => {
                    ty == "array"
                        && props[k]["maxItems"] == a.len()
                        && props[k]["minItems"] == a.len()
                }
                serde_json::Value::Null => ty[1] == "null",
                serde_json::Value::Number(n) if n.is_u64() => ty == "integer" || ty[0] == "number",
                serde_json::Value::Number(_) => ty[0] == "number",
                _ => false,
            };
            assert!(ok, "{k}: {x} against {ty}");
        }
        value
    }

    #[test]
    fn json_has_every_field_by_name_and_its_schema() {
        let mut s = SensorSample::zeroed();
        s.tick = 1234;
        s.gyro_radps = [0.5, f64::NAN, -1.25];
        let v = json_matches_schema(&s, 11);
        assert_eq!(v["tick"], 1234);
        assert_eq!(v["gyro_radps"][0], 0.5);
        assert!(v["gyro_radps"][1].is_null());
        assert_eq!(v["gyro_radps"][2], -1.25);
        let mut h = HealthSample::zeroed();
        h.health_w = [1.0, 0.8, 1.0, 1.0];
        h.cmd_tick = crate::samples::NO_TICK;
        let v = json_matches_schema(&h, 18);
        assert_eq!(v["health_w"][1], 0.8);
        assert_eq!(v["cmd_tick"].as_u64(), Some(u64::MAX));
        json_matches_schema(&CommandSample::zeroed(), 16);
        json_matches_schema(&TruthSample::zeroed(), 15);
        let mut schema = String::new();
        TruthSample::schema(&mut schema);
        assert!(schema.starts_with(r#"{"title":"quadfdi.TruthSample""#));
    }
}
