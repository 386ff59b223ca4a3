//! A run's streams as Foxglove reads them: written to `run.mcap` ([`record`], for Foxglove and
//! PlotJuggler) or served live on Foxglove's WebSocket protocol ([`server`]). Both take the
//! same messages from one [`Encoder`], so the live view and the file cannot differ
//! (docs/MCAP.md gives the topics, frames and what the layout file shows).
//!
//! Every stream is its own channel of JSON messages with a JSON Schema (`jsonschema` /
//! `json`): both viewers decode that without plugins, the schemas come from the samples' own
//! field lists ([`shared_types::encode::Json`]) so they cannot drift from docs/LAYOUT.md, and a
//! user can read a message with nothing but a JSON parser. Protobuf would be smaller on disk,
//! but needs compiled descriptors for every sample; the zstd-compressed chunks take most of
//! the difference back. The pose is a `foxglove.FrameTransform` and declarations and mode
//! changes are `foxglove.Log` messages, so Foxglove's 3D and Log panels show them as they are.
//!
//! Log time is the sample's own tick on the simulated clock (the same in every mode, so
//! in-process, lockstep, realtime and replayed runs line up); publish time is the stamp the
//! publishing process put on it (the log time again in-process and in replay).
//!
//! The monitor encodes and writes: the flight processes never see either. A write error stops
//! the recording, is kept for the report and never holds the flight up; a slow viewer loses
//! messages, counted, and never holds the monitor up.

pub mod record;
pub mod server;

pub use record::{Counts, FILE, McapRecorder};

use crate::score::Declaration;
use shared_types::encode::Json;
use shared_types::{CommandSample, FlightMode, HealthSample, SensorSample, TruthSample};
use std::fmt::Write as _;

/// The topics of run.mcap.
pub mod topic {
    /// SensorSample, every tick.
    pub const SENSOR: &str = "/sensor";
    /// CommandSample, every tick.
    pub const COMMAND: &str = "/command";
    /// HealthSample, every tick the FDI answered.
    pub const HEALTH: &str = "/health";
    /// TruthSample, every tick (simulated runs).
    pub const TRUTH: &str = "/truth";
    /// `foxglove.FrameTransform`: `world` → `ned` once, then `ned` → `body` every tick.
    pub const TF: &str = "/tf";
    /// `foxglove.Log`: each declaration and change of kind by the FDI.
    pub const DECLARATIONS: &str = "/fdi/declarations";
    /// `foxglove.Log`: each change of flight mode.
    pub const MODE: &str = "/flight/mode";
}

/// Frame names of the transforms.
pub mod frame {
    /// North, west, up: the display frame (z up, as the 3D panel's camera expects).
    pub const WORLD: &str = "world";
    /// North, east, down: the frame of every position in the samples.
    pub const NED: &str = "ned";
    /// Forward, right, down: the vehicle.
    pub const BODY: &str = "body";
}

/// `foxglove.FrameTransform` as a JSON Schema (Foxglove's message, its field names).
const FRAME_TRANSFORM_SCHEMA: &str = r#"{"title":"foxglove.FrameTransform","type":"object","properties":{"timestamp":{"type":"object","properties":{"sec":{"type":"integer","minimum":0},"nsec":{"type":"integer","minimum":0,"maximum":999999999}}},"parent_frame_id":{"type":"string"},"child_frame_id":{"type":"string"},"translation":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"}}},"rotation":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"},"w":{"type":"number"}}}}}"#;

/// `foxglove.Log` as a JSON Schema, with the declaration's own fields beside Foxglove's
/// (a viewer that knows `foxglove.Log` ignores the rest).
const LOG_SCHEMA: &str = r#"{"title":"foxglove.Log","type":"object","properties":{"timestamp":{"type":"object","properties":{"sec":{"type":"integer","minimum":0},"nsec":{"type":"integer","minimum":0,"maximum":999999999}}},"level":{"type":"integer","description":"0 unknown, 1 debug, 2 info, 3 warning, 4 error, 5 fatal"},"message":{"type":"string"},"name":{"type":"string"},"file":{"type":"string"},"line":{"type":"integer","minimum":0},"t_s":{"type":"number","description":"simulated time, s"},"motor":{"type":"integer","description":"motor 1-4 (0 for a mode change)"},"event":{"type":"string","description":"declared | classified | mode"},"kind":{"type":"string","description":"loss | total | stuck | intermittent, or the new flight mode"},"gamma":{"type":["number","null"],"description":"the FDI's estimated loss of the motor then"}}}"#;

/// `foxglove.Log` levels used.
#[derive(Debug, Clone, Copy)]
enum Level {
    Info = 2,
    Error = 4,
}

/// One tick's samples as the monitor joined them (any may be missing).
#[derive(Debug, Clone, Copy)]
pub struct TickSamples<'a> {
    /// The tick.
    pub tick: u64,
    /// Sensor sample.
    pub sensor: Option<&'a SensorSample>,
    /// Command answering it.
    pub command: Option<&'a CommandSample>,
    /// Health sample answering it.
    pub health: Option<&'a HealthSample>,
    /// The plant's truth.
    pub truth: Option<&'a TruthSample>,
}

/// One declaration or change of kind, as the log message says it.
#[derive(Debug, Clone, Copy)]
pub struct DeclarationNote<'a> {
    /// Tick.
    pub tick: u64,
    /// Motor 1–4.
    pub motor: u8,
    /// `declared` or `classified`.
    pub event: &'a str,
    /// Kind name.
    pub kind: &'a str,
    /// γ̂ of the motor then, if known.
    pub gamma: Option<f64>,
}

impl DeclarationNote<'_> {
    /// What a person reads: "Motor 3 declared: loss, 16 % thrust lost" (the same words in
    /// run.mcap's log and the ground station's STATUSTEXT, at most 50 characters).
    pub fn message(&self) -> String {
        let gamma = self.gamma.map_or(String::new(), |g| {
            format!(", {:.0} % thrust lost", 100.0 * g.clamp(0.0, 1.0))
        });
        format!("Motor {} {}: {}{gamma}", self.motor, self.event, self.kind)
    }
}

/// The channels, in the order of their ids (run.mcap's and the live server's).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Channel {
    /// [`topic::SENSOR`].
    Sensor,
    /// [`topic::COMMAND`].
    Command,
    /// [`topic::HEALTH`].
    Health,
    /// [`topic::TRUTH`].
    Truth,
    /// [`topic::TF`].
    Tf,
    /// [`topic::DECLARATIONS`].
    Declarations,
    /// [`topic::MODE`].
    Mode,
}

impl Channel {
    /// Every channel.
    pub const ALL: [Self; 7] = [
        Self::Sensor,
        Self::Command,
        Self::Health,
        Self::Truth,
        Self::Tf,
        Self::Declarations,
        Self::Mode,
    ];

    /// Its place in [`Channel::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }

    /// Its topic.
    pub fn topic(self) -> &'static str {
        match self {
            Self::Sensor => topic::SENSOR,
            Self::Command => topic::COMMAND,
            Self::Health => topic::HEALTH,
            Self::Truth => topic::TRUTH,
            Self::Tf => topic::TF,
            Self::Declarations => topic::DECLARATIONS,
            Self::Mode => topic::MODE,
        }
    }

    /// The name of its schema.
    pub fn schema_name(self) -> &'static str {
        match self {
            Self::Sensor => "quadfdi.SensorSample",
            Self::Command => "quadfdi.CommandSample",
            Self::Health => "quadfdi.HealthSample",
            Self::Truth => "quadfdi.TruthSample",
            Self::Tf => "foxglove.FrameTransform",
            Self::Declarations | Self::Mode => "foxglove.Log",
        }
    }

    /// Its JSON Schema (`jsonschema`; the messages are `json`).
    pub fn schema(self) -> String {
        let mut s = String::new();
        match self {
            Self::Sensor => SensorSample::schema(&mut s),
            Self::Command => CommandSample::schema(&mut s),
            Self::Health => HealthSample::schema(&mut s),
            Self::Truth => TruthSample::schema(&mut s),
            Self::Tf => s.push_str(FRAME_TRANSFORM_SCHEMA),
            Self::Declarations | Self::Mode => s.push_str(LOG_SCHEMA),
        }
        s
    }
}

/// Message encoding and schema encoding of every channel.
pub const ENCODING: &str = "json";
/// See [`ENCODING`].
pub const SCHEMA_ENCODING: &str = "jsonschema";

/// Where the encoded messages go: run.mcap or the live server.
pub trait Sink {
    /// Whether anyone takes messages of `ch` now (an [`Encoder`] does not encode them if not).
    fn wants(&self, _ch: Channel) -> bool {
        true
    }
    /// Take one message: `log_ns` on the simulated clock, `publish_ns` its sender's stamp.
    fn write(&mut self, ch: Channel, log_ns: u64, publish_ns: u64, payload: &str);
    /// Take a message that stays true for the whole run (the `world` → `ned` transform): a
    /// viewer that joins later must still get it.
    fn write_static(&mut self, ch: Channel, log_ns: u64, payload: &str) {
        self.write(ch, log_ns, log_ns, payload);
    }
    /// The simulated time reached.
    fn time(&mut self, _log_ns: u64) {}
}

/// Turns ticks, declarations and mode changes into Foxglove messages for a [`Sink`].
pub struct Encoder<S> {
    sink: S,
    tick_ns: u64,
    text: String,
    mode: Option<u8>,
    /// Scorer declarations already written.
    scored: usize,
}

impl<S: Sink> Encoder<S> {
    /// Messages for `sink` of a vehicle sampled every `tick_s` seconds, starting with the
    /// static `world` → `ned` transform.
    pub fn new(sink: S, tick_s: f64) -> Self {
        let mut e = Self {
            sink,
            tick_ns: (tick_s * 1e9).round() as u64,
            text: String::with_capacity(1024),
            mode: None,
            scored: 0,
        };
        transform_json(
            &mut e.text,
            0,
            frame::WORLD,
            frame::NED,
            [0.0; 3],
            [0.0, 1.0, 0.0, 0.0],
        );
        e.sink.write_static(Channel::Tf, 0, &e.text);
        e
    }

    /// The sink.
    pub fn sink(&self) -> &S {
        &self.sink
    }

    /// The sink, to finish it.
    pub fn sink_mut(&mut self) -> &mut S {
        &mut self.sink
    }

    /// Encode one tick: the time, each sample present on its channel, the pose, a mode change.
    pub fn tick(&mut self, s: &TickSamples) {
        let t = s.tick * self.tick_ns;
        self.sink.time(t);
        if let Some(x) = s.sensor {
            self.sample(Channel::Sensor, t, x.stamp_ns, x);
        }
        if let Some(x) = s.command {
            self.sample(Channel::Command, t, x.stamp_ns, x);
            self.mode_change(s.tick, x.mode);
        }
        if let Some(x) = s.health {
            self.sample(Channel::Health, t, x.stamp_ns, x);
        }
        if let Some(x) = s.truth {
            self.sample(Channel::Truth, t, x.stamp_ns, x);
        }
        if self.sink.wants(Channel::Tf)
            && let Some((pos, q)) = pose(s)
        {
            self.text.clear();
            transform_json(&mut self.text, t, frame::NED, frame::BODY, pos, q);
            self.sink.write(Channel::Tf, t, t, &self.text);
        }
    }

    /// Encode a scored tick: its samples, then the declarations the scorer found that are not
    /// written yet (`all` is [`Scorer::declarations`](crate::score::Scorer::declarations), γ̂
    /// from the tick's health sample).
    pub fn scored_tick(&mut self, s: &TickSamples, all: &[Declaration]) {
        self.tick(s);
        let new = all.get(self.scored..).unwrap_or_default();
        self.scored = all.len();
        for d in new {
            let m = d.motor;
            let note = DeclarationNote {
                tick: d.tick,
                motor: m as u8 + 1,
                event: d.event.name(),
                kind: d.kind.name(),
                gamma: s.health.filter(|h| h.tick == d.tick).map(|h| h.gamma[m]),
            };
            self.declarations(&[note]);
        }
    }

    /// Encode declarations (in tick order).
    pub fn declarations(&mut self, notes: &[DeclarationNote]) {
        for d in notes {
            let message = d.message();
            let note = Note {
                tick: d.tick,
                level: Level::Error,
                message: &message,
                motor: d.motor,
                event: d.event,
                kind: d.kind,
                gamma: d.gamma,
            };
            self.log(Channel::Declarations, &note);
        }
    }

    fn mode_change(&mut self, tick: u64, mode: u8) {
        if self.mode == Some(mode) {
            return;
        }
        let from = self.mode.map_or("start", mode_name);
        let to = mode_name(mode);
        self.mode = Some(mode);
        let message = format!("flight mode {from} -> {to}");
        let note = Note {
            tick,
            level: Level::Info,
            message: &message,
            motor: 0,
            event: "mode",
            kind: to,
            gamma: None,
        };
        self.log(Channel::Mode, &note);
    }

    fn sample<T: Json>(&mut self, ch: Channel, log_ns: u64, stamp_ns: u64, v: &T) {
        if !self.sink.wants(ch) {
            return;
        }
        self.text.clear();
        v.json(&mut self.text);
        let publish = if stamp_ns == 0 { log_ns } else { stamp_ns };
        self.sink.write(ch, log_ns, publish, &self.text);
    }

    fn log(&mut self, ch: Channel, n: &Note) {
        let t = n.tick * self.tick_ns;
        self.text.clear();
        let gamma = n.gamma.filter(|g| g.is_finite());
        let _ = write!(
            self.text,
            r#"{{"timestamp":{},"level":{},"message":{},"name":"quadfdi","file":"","line":0,"t_s":{},"motor":{},"event":"{}","kind":"{}","gamma":{}}}"#,
            Stamp(t),
            n.level as u8,
            serde_json::Value::from(n.message),
            t as f64 * 1e-9,
            n.motor,
            n.event,
            n.kind,
            gamma.map_or("null".to_string(), |g| g.to_string())
        );
        self.sink.write(ch, t, t, &self.text);
    }
}

/// A `foxglove.FrameTransform` from `parent` to `child` at `t_ns`.
fn transform_json(
    out: &mut String,
    t_ns: u64,
    parent: &str,
    child: &str,
    p: [f64; 3],
    q_wxyz: [f64; 4],
) {
    let [w, x, y, z] = q_wxyz;
    let _ = write!(
        out,
        r#"{{"timestamp":{},"parent_frame_id":"{parent}","child_frame_id":"{child}","translation":{{"x":{},"y":{},"z":{}}},"rotation":{{"x":{x},"y":{y},"z":{z},"w":{w}}}}}"#,
        Stamp(t_ns),
        p[0],
        p[1],
        p[2]
    );
}

/// One `foxglove.Log` message.
struct Note<'a> {
    tick: u64,
    level: Level,
    message: &'a str,
    motor: u8,
    event: &'a str,
    kind: &'a str,
    gamma: Option<f64>,
}

/// `{"sec":…,"nsec":…}` of a time in ns.
struct Stamp(u64);

impl std::fmt::Display for Stamp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            r#"{{"sec":{},"nsec":{}}}"#,
            self.0 / 1_000_000_000,
            self.0 % 1_000_000_000
        )
    }
}

/// The vehicle's pose in NED: the truth where there is one, else what the sensor says (a
/// replayed log), as position and quaternion (w, x, y, z), body → NED. None if not finite.
fn pose(s: &TickSamples) -> Option<([f64; 3], [f64; 4])> {
    let (p, q) = match (s.truth, s.sensor) {
        (Some(t), _) => (t.pos_ned_m, t.quat),
        (None, Some(x)) => {
            let [roll, pitch, yaw] = x.euler_rad;
            let q = nalgebra::UnitQuaternion::from_euler_angles(roll, pitch, yaw);
            (x.pos_ned_m, [q.w, q.i, q.j, q.k])
        }
        (None, None) => return None,
    };
    (p.iter().chain(&q).all(|v| v.is_finite())).then_some((p, q))
}

/// Lower-case name of a flight mode byte.
fn mode_name(mode: u8) -> &'static str {
    FlightMode::from_u8(mode).map_or("unknown", FlightMode::name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamps_split_seconds_and_nanoseconds() {
        assert_eq!(
            Stamp(12_000_000_345).to_string(),
            r#"{"sec":12,"nsec":345}"#
        );
    }

    #[test]
    fn the_pose_of_a_log_without_truth_comes_from_the_sensor_euler_angles() {
        let mut s = SensorSample::zeroed();
        s.euler_rad = [0.0, 0.0, std::f64::consts::FRAC_PI_2];
        s.pos_ned_m = [1.0, 2.0, -3.0];
        let t = TickSamples {
            tick: 5,
            sensor: Some(&s),
            command: None,
            health: None,
            truth: None,
        };
        let (p, q) = pose(&t).expect("a pose");
        assert_eq!(p, [1.0, 2.0, -3.0]);
        let h = std::f64::consts::FRAC_PI_4;
        for (a, b) in q.iter().zip([h.cos(), 0.0, 0.0, h.sin()]) {
            assert!((a - b).abs() < 1e-12, "{q:?}");
        }
        let mut bad = s;
        bad.pos_ned_m[0] = f64::NAN;
        assert!(
            pose(&TickSamples {
                sensor: Some(&bad),
                ..t
            })
            .is_none()
        );
    }
}
