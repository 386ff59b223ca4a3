//! `run.mcap`: a run's streams in the MCAP container, for Foxglove and PlotJuggler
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
//! The monitor writes the file: the flight processes never see it. A write error stops the
//! recording, is kept for the report and never holds the flight up.

use crate::score::Declaration;
use anyhow::{Context, Result};
use mcap::records::MessageHeader;
use mcap::{Compression, WriteOptions, Writer};
use shared_types::encode::Json;
use shared_types::{CommandSample, FlightMode, HealthSample, SensorSample, TruthSample};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// File name in a run folder.
pub const FILE: &str = "run.mcap";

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

/// Channel ids.
#[derive(Debug, Clone, Copy)]
struct Channels {
    sensor: u16,
    command: u16,
    health: u16,
    truth: u16,
    tf: u16,
    declarations: u16,
    mode: u16,
}

/// Writes run.mcap as the ticks are handed on.
pub struct McapRecorder {
    path: PathBuf,
    out: Option<Writer<BufWriter<std::fs::File>>>,
    ch: Channels,
    tick_ns: u64,
    text: String,
    sequence: u32,
    mode: Option<u8>,
    /// Scorer declarations already written.
    scored: usize,
    error: Option<String>,
}

impl std::fmt::Debug for McapRecorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("McapRecorder")
            .field("path", &self.path)
            .field("error", &self.error)
            .finish_non_exhaustive()
    }
}

/// Messages per topic, as the file's own statistics count them.
pub type Counts = BTreeMap<String, u64>;

impl McapRecorder {
    /// Create `path` for a vehicle sampled every `tick_s` seconds: schemas, channels and the
    /// static `world` → `ned` transform.
    pub fn create(path: &Path, tick_s: f64) -> Result<Self> {
        let file =
            std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
        // zstd level 1 in the monitor's own thread: the default (level 3 on a pool of one worker
        // thread per core) took 4 s of CPU for a 60 s run and put threads beside the flight
        // processes.
        let mut w = WriteOptions::new()
            .compression(Some(Compression::Zstd))
            .compression_level(1)
            .compression_threads(0)
            .profile("")
            .library(concat!("quadfdi ", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::with_capacity(1 << 20, file))
            .with_context(|| format!("writing {}", path.display()))?;
        let ch = Self::channels(&mut w).with_context(|| format!("writing {}", path.display()))?;
        let mut r = Self {
            path: path.to_path_buf(),
            out: Some(w),
            ch,
            tick_ns: (tick_s * 1e9).round() as u64,
            text: String::with_capacity(1024),
            sequence: 0,
            mode: None,
            scored: 0,
            error: None,
        };
        r.transform(
            0,
            0,
            frame::WORLD,
            frame::NED,
            [0.0; 3],
            [0.0, 1.0, 0.0, 0.0],
        );
        Ok(r)
    }

    fn channels(w: &mut Writer<BufWriter<std::fs::File>>) -> mcap::McapResult<Channels> {
        let none = BTreeMap::new();
        let mut sample = |topic: &str, name: &str, schema: &str| {
            let id = w.add_schema(name, "jsonschema", schema.as_bytes())?;
            w.add_channel(id, topic, "json", &none)
        };
        let schema_of = |f: fn(&mut String)| {
            let mut s = String::new();
            f(&mut s);
            s
        };
        Ok(Channels {
            sensor: sample(
                topic::SENSOR,
                "quadfdi.SensorSample",
                &schema_of(SensorSample::schema),
            )?,
            command: sample(
                topic::COMMAND,
                "quadfdi.CommandSample",
                &schema_of(CommandSample::schema),
            )?,
            health: sample(
                topic::HEALTH,
                "quadfdi.HealthSample",
                &schema_of(HealthSample::schema),
            )?,
            truth: sample(
                topic::TRUTH,
                "quadfdi.TruthSample",
                &schema_of(TruthSample::schema),
            )?,
            tf: sample(topic::TF, "foxglove.FrameTransform", FRAME_TRANSFORM_SCHEMA)?,
            declarations: sample(topic::DECLARATIONS, "foxglove.Log", LOG_SCHEMA)?,
            mode: sample(topic::MODE, "foxglove.Log", LOG_SCHEMA)?,
        })
    }

    /// Record one tick: each sample present on its channel, the pose, a mode change.
    pub fn tick(&mut self, s: &TickSamples) {
        let t = s.tick * self.tick_ns;
        if let Some(x) = s.sensor {
            self.sample(self.ch.sensor, t, x.stamp_ns, x);
        }
        if let Some(x) = s.command {
            self.sample(self.ch.command, t, x.stamp_ns, x);
            self.mode_change(s.tick, x.mode);
        }
        if let Some(x) = s.health {
            self.sample(self.ch.health, t, x.stamp_ns, x);
        }
        if let Some(x) = s.truth {
            self.sample(self.ch.truth, t, x.stamp_ns, x);
        }
        if let Some((pos, q)) = pose(s) {
            self.transform(t, t, frame::NED, frame::BODY, pos, q);
        }
    }

    /// Record a scored tick: its samples, then the declarations the scorer found that are not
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

    /// Record declarations (in tick order).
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
            self.log(self.ch.declarations, &note);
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
        self.log(self.ch.mode, &note);
    }

    fn sample<T: Json>(&mut self, channel: u16, log_ns: u64, stamp_ns: u64, v: &T) {
        self.text.clear();
        v.json(&mut self.text);
        let publish = if stamp_ns == 0 { log_ns } else { stamp_ns };
        self.write(channel, log_ns, publish);
    }

    fn transform(
        &mut self,
        log_ns: u64,
        publish_ns: u64,
        parent: &str,
        child: &str,
        p: [f64; 3],
        q_wxyz: [f64; 4],
    ) {
        self.text.clear();
        let [w, x, y, z] = q_wxyz;
        let _ = write!(
            self.text,
            r#"{{"timestamp":{},"parent_frame_id":"{parent}","child_frame_id":"{child}","translation":{{"x":{},"y":{},"z":{}}},"rotation":{{"x":{x},"y":{y},"z":{z},"w":{w}}}}}"#,
            Stamp(log_ns),
            p[0],
            p[1],
            p[2]
        );
        self.write(self.ch.tf, log_ns, publish_ns);
    }

    fn log(&mut self, channel: u16, n: &Note) {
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
        self.write(channel, t, t);
    }

    fn write(&mut self, channel_id: u16, log_time: u64, publish_time: u64) {
        let Some(w) = self.out.as_mut() else {
            return;
        };
        let header = MessageHeader {
            channel_id,
            sequence: self.sequence,
            log_time,
            publish_time,
        };
        self.sequence = self.sequence.wrapping_add(1);
        if let Err(e) = w.write_to_known_channel(&header, self.text.as_bytes()) {
            self.error = Some(format!("writing {}: {e}", self.path.display()));
            self.out = None;
        }
    }

    /// Close the file: its summary, index and statistics. Messages per topic, or the first
    /// error met.
    pub fn finish(&mut self) -> std::result::Result<Counts, String> {
        if let Some(e) = &self.error {
            return Err(e.clone());
        }
        let Some(mut w) = self.out.take() else {
            return Err(format!("{} already finished", self.path.display()));
        };
        let summary = w
            .finish()
            .map_err(|e| format!("finishing {}: {e}", self.path.display()))?;
        let stats = summary.stats.unwrap_or_default();
        Ok(summary
            .channels
            .values()
            .map(|c| {
                let n = stats.channel_message_counts.get(&c.id).copied();
                (c.topic.clone(), n.unwrap_or(0))
            })
            .collect())
    }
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
