//! The FDI's verdicts for a ground station: MAVLink 2 over UDP (README "Ground station").
//!
//! The monitor speaks MAVLink, not a flight process: it already receives every health sample,
//! and a ground station's link must never hold up the 1 kHz loop. As health samples arrive, in
//! the order the FDI published them:
//!
//! - `HEARTBEAT` once a second: a quadrotor (`MAV_TYPE_QUADROTOR`, `MAV_AUTOPILOT_GENERIC`),
//!   `MAV_STATE_ACTIVE`, and `MAV_STATE_CRITICAL` once a motor is declared (it flies on, on
//!   three);
//! - `STATUSTEXT` at `MAV_SEVERITY_CRITICAL` on the very health sample that declares a motor
//!   ("Motor 3 declared: loss, 20 % thrust lost"), at `MAV_SEVERITY_WARNING` when a declared
//!   motor's kind changes ("Motor 3 classified: stuck"): the words of run.mcap's log;
//! - `NAMED_VALUE_FLOAT` `W1`–`W4` (the health observer's W) and `gamma1`–`gamma4` (γ̂) five
//!   times a second;
//! - `SYS_STATUS` once a second: `MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS` present and enabled, its
//!   health bit set until a motor is declared.
//!
//! `time_boot_ms` is the flight's tick (1 ms each). The link only sends (`udpout`): a send that
//! fails — no listener yet, a full socket buffer — is counted and the flight goes on; the count
//! is in report.json's notes.

use crate::foxglove::DeclarationNote;
use crate::score::{DeclarationEvent, verdict_changes};
use mavlink::dialects::common::{
    HEARTBEAT_DATA, MavAutopilot, MavMessage, MavModeFlag, MavSeverity, MavState,
    MavSysStatusSensor, MavType, NAMED_VALUE_FLOAT_DATA, STATUSTEXT_DATA, SYS_STATUS_DATA,
};
use mavlink::{MavConnection, MavHeader, MavlinkVersion};
use shared_types::{FaultKinds, HealthSample, MotorSet};

/// Where ground stations listen by default (QGroundControl, MAVProxy).
pub const DEFAULT_ADDR: &str = "127.0.0.1:14550";

/// Our MAVLink system id: the vehicle.
const SYSTEM_ID: u32 = 1;
/// Our component id: `MAV_COMP_ID_AUTOPILOT1`, which ground stations list as the vehicle.
const COMPONENT_ID: u8 = 1;

/// NAMED_VALUE_FLOAT names per motor (constants: nothing is formatted per sample).
const W_NAMES: [&str; 4] = ["W1", "W2", "W3", "W4"];
const GAMMA_NAMES: [&str; 4] = ["gamma1", "gamma2", "gamma3", "gamma4"];

/// Ticks between messages of each periodic kind.
#[derive(Debug, Clone, Copy)]
struct Cadence {
    heartbeat: u64,
    values: u64,
    status: u64,
}

const CADENCE: Cadence = Cadence {
    heartbeat: 1000,
    values: 200,
    status: 1000,
};

/// The next tick each periodic kind is due at.
#[derive(Debug, Clone, Copy, Default)]
struct Due {
    heartbeat: u64,
    values: u64,
    status: u64,
}

/// What went out, and what did not.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkCounts {
    /// Messages sent.
    pub sent: u64,
    /// Sends that failed (counted, not retried).
    pub failed: u64,
    /// STATUSTEXT messages among the sent.
    pub texts: u64,
}

/// A MAVLink stream of one run's verdicts to one address.
pub struct GroundLink {
    conn: mavlink::Connection<MavMessage>,
    address: String,
    verdict: (MotorSet, FaultKinds),
    due: Due,
    counts: LinkCounts,
}

impl GroundLink {
    /// Open `udpout` to `address` (`HOST:PORT`). Nothing is sent until the first health sample.
    pub fn connect(address: &str) -> std::io::Result<Self> {
        let mut conn = mavlink::connect::<MavMessage>(&format!("udpout:{address}"))?;
        conn.set_protocol_version(MavlinkVersion::V2);
        Ok(Self {
            conn,
            address: address.to_string(),
            verdict: (MotorSet::EMPTY, FaultKinds::default()),
            due: Due::default(),
            counts: LinkCounts::default(),
        })
    }

    /// The address it sends to.
    pub fn address(&self) -> &str {
        &self.address
    }

    /// What went out so far.
    pub fn counts(&self) -> LinkCounts {
        self.counts
    }

    /// One health sample, as it arrives: declarations first (they are what a ground station
    /// must see at once), then whatever periodic message is due.
    pub fn on_health(&mut self, h: &HealthSample) {
        self.declarations(h);
        self.periodic(h);
    }

    fn declarations(&mut self, h: &HealthSample) {
        let now = (h.declared(), h.kinds());
        for (m, event, kind) in verdict_changes(self.verdict, now) {
            let note = DeclarationNote {
                tick: h.tick,
                motor: m as u8 + 1,
                event: event.name(),
                kind: kind.name(),
                gamma: Some(h.gamma[m]),
            };
            let severity = match event {
                DeclarationEvent::Declared => MavSeverity::MAV_SEVERITY_CRITICAL,
                DeclarationEvent::Classified => MavSeverity::MAV_SEVERITY_WARNING,
            };
            let text = STATUSTEXT_DATA {
                severity,
                text: note.message().as_str().into(),
            };
            if self.send(&MavMessage::STATUSTEXT(text)) {
                self.counts.texts += 1;
            }
        }
        self.verdict = now;
    }

    fn periodic(&mut self, h: &HealthSample) {
        let declared = !h.declared().is_empty();
        if h.tick >= self.due.heartbeat {
            self.due.heartbeat = h.tick + CADENCE.heartbeat;
            self.send(&heartbeat(declared));
        }
        if h.tick >= self.due.values {
            self.due.values = h.tick + CADENCE.values;
            for m in 0..4 {
                self.send(&named_value(h.tick, W_NAMES[m], h.health_w[m]));
                self.send(&named_value(h.tick, GAMMA_NAMES[m], h.gamma[m]));
            }
        }
        if h.tick >= self.due.status {
            self.due.status = h.tick + CADENCE.status;
            self.send(&sys_status(declared));
        }
    }

    /// Send one message; false (and counted) when it did not go out.
    fn send(&mut self, msg: &MavMessage) -> bool {
        let header = MavHeader {
            system_id: SYSTEM_ID,
            component_id: COMPONENT_ID,
            sequence: 0,
        };
        match self.conn.send(&header, msg) {
            Ok(_) => {
                self.counts.sent += 1;
                true
            }
            Err(_) => {
                self.counts.failed += 1;
                false
            }
        }
    }
}

fn heartbeat(declared: bool) -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_QUADROTOR,
        autopilot: MavAutopilot::MAV_AUTOPILOT_GENERIC,
        base_mode: MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED,
        system_status: if declared {
            MavState::MAV_STATE_CRITICAL
        } else {
            MavState::MAV_STATE_ACTIVE
        },
        mavlink_version: 3,
    })
}

fn named_value(tick: u64, name: &str, value: f64) -> MavMessage {
    MavMessage::NAMED_VALUE_FLOAT(NAMED_VALUE_FLOAT_DATA {
        time_boot_ms: tick as u32,
        name: name.into(),
        value: value as f32,
    })
}

fn sys_status(declared: bool) -> MavMessage {
    let motors = MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS;
    MavMessage::SYS_STATUS(SYS_STATUS_DATA {
        onboard_control_sensors_present: motors,
        onboard_control_sensors_enabled: motors,
        onboard_control_sensors_health: if declared {
            MavSysStatusSensor::empty()
        } else {
            motors
        },
        ..Default::default()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn health(tick: u64, mask: u8, kinds: u8, gamma: f64) -> HealthSample {
        HealthSample {
            tick,
            fault_mask: mask,
            kind: kinds,
            gamma: [0.0, 0.0, gamma, 0.0],
            health_w: [1.0, 1.0, 1.0 - gamma, 1.0],
            ..HealthSample::zeroed()
        }
    }

    /// A MAVLink listener on a free local port, and a link to it.
    fn pair() -> (mavlink::Connection<MavMessage>, GroundLink) {
        let port = std::net::UdpSocket::bind("127.0.0.1:0")
            .and_then(|s| s.local_addr())
            .unwrap()
            .port();
        let addr = format!("127.0.0.1:{port}");
        let rx = mavlink::connect::<MavMessage>(&format!("udpin:{addr}")).unwrap();
        (rx, GroundLink::connect(&addr).unwrap())
    }

    /// Everything the listener got, once nothing more came for 100 ms.
    fn received(rx: &mavlink::Connection<MavMessage>) -> Vec<MavMessage> {
        let mut out = Vec::new();
        let mut quiet = std::time::Instant::now();
        while quiet.elapsed() < std::time::Duration::from_millis(100) {
            match rx.try_recv() {
                Ok((_, m)) => {
                    out.push(m);
                    quiet = std::time::Instant::now();
                }
                Err(_) => std::thread::sleep(std::time::Duration::from_millis(1)),
            }
        }
        out
    }

    #[test]
    fn a_declaration_is_one_critical_statustext_and_the_heartbeat_turns_critical() {
        let (rx, mut link) = pair();
        link.on_health(&health(0, 0, 0, 0.0));
        // Motor 3 declared (bit 2), loss (kind bits 00), γ̂ 0.2.
        link.on_health(&health(1, 0b100, 0, 0.2));
        link.on_health(&health(2, 0b100, 0, 0.21)); // nothing new
        // Its kind becomes stuck (2 in bits 4–5).
        link.on_health(&health(3, 0b100, 2 << 4, 0.21));
        link.on_health(&health(1000, 0b100, 2 << 4, 0.21)); // the next heartbeat is due
        let got = received(&rx);
        let texts: Vec<(MavSeverity, String)> = got
            .iter()
            .filter_map(|m| match m {
                MavMessage::STATUSTEXT(t) => Some((t.severity, t.text.to_str().unwrap().into())),
                _ => None,
            })
            .collect();
        assert_eq!(
            texts,
            [
                (
                    MavSeverity::MAV_SEVERITY_CRITICAL,
                    "Motor 3 declared: loss, 20 % thrust lost".to_string()
                ),
                (
                    MavSeverity::MAV_SEVERITY_WARNING,
                    "Motor 3 classified: stuck, 21 % thrust lost".to_string()
                ),
            ]
        );
        let states: Vec<MavState> = got
            .iter()
            .filter_map(|m| match m {
                MavMessage::HEARTBEAT(h) => Some(h.system_status),
                _ => None,
            })
            .collect();
        assert_eq!(
            states,
            [MavState::MAV_STATE_ACTIVE, MavState::MAV_STATE_CRITICAL]
        );
        let health_bits: Vec<bool> = got
            .iter()
            .filter_map(|m| match m {
                MavMessage::SYS_STATUS(s) => Some(
                    s.onboard_control_sensors_health
                        .contains(MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS),
                ),
                _ => None,
            })
            .collect();
        assert_eq!(health_bits, [true, false]);
        let w3: Vec<f32> = got
            .iter()
            .filter_map(|m| match m {
                MavMessage::NAMED_VALUE_FLOAT(v) if v.name.to_str().unwrap() == "W3" => {
                    Some(v.value)
                }
                _ => None,
            })
            .collect();
        assert_eq!(w3, [1.0, 0.79]);
        assert_eq!(link.counts().failed, 0);
        assert_eq!(link.counts().texts, 2);
    }

    #[test]
    fn nobody_listening_is_counted_not_fatal() {
        let (rx, mut link) = pair();
        drop(rx);
        for tick in 0..3000 {
            link.on_health(&health(tick, 0, 0, 0.0));
        }
        let c = link.counts();
        // Heartbeat and SYS_STATUS at 0, 1000, 2000; eight values at every 200th tick.
        assert_eq!(c.sent + c.failed, 3 + 15 * 8 + 3, "{c:?}");
    }
}
