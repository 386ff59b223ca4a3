//! Mission reference (docs/ARCHITECTURE.md §4, thesis §5.2): a list of straight segments flown with a
//! trapezoidal speed profile (accelerate at [`ACCEL_MPS2`], cruise, stop at the end), so the
//! reference has a continuous velocity and a bounded acceleration that the outer loop can feed
//! forward. The square stops at each corner: north, east, south, west, back to the start point.

use nalgebra::Vector3;
use shared_types::scenario::{MissionConfig, MissionKind};

/// Acceleration of the reference along a segment, m/s².
pub const ACCEL_MPS2: f64 = 0.5;
/// Climb speed during take-off, m/s.
pub const CLIMB_MPS: f64 = 1.0;
/// Pause between the end of the climb and the first leg, s.
pub const PAUSE_S: f64 = 1.0;

/// Position, velocity and acceleration of the reference, NED.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reference {
    /// m.
    pub pos: Vector3<f64>,
    /// m/s.
    pub vel: Vector3<f64>,
    /// m/s².
    pub acc: Vector3<f64>,
}

#[derive(Debug, Clone, Copy)]
struct Segment {
    from: Vector3<f64>,
    to: Vector3<f64>,
    start_s: f64,
    speed: f64,
    /// Ramp time and total time of the trapezoid.
    t_acc: f64,
    t_total: f64,
}

impl Segment {
    fn new(from: Vector3<f64>, to: Vector3<f64>, start_s: f64, vmax: f64) -> Self {
        let len = (to - from).norm();
        // Triangle profile when the segment is too short to reach vmax.
        let v = vmax.min((len * ACCEL_MPS2).sqrt());
        let t_acc = if v > 0.0 { v / ACCEL_MPS2 } else { 0.0 };
        let t_total = if v > 0.0 {
            2.0 * t_acc + (len - v * t_acc) / v
        } else {
            0.0
        };
        Self {
            from,
            to,
            start_s,
            speed: v,
            t_acc,
            t_total,
        }
    }

    fn end_s(&self) -> f64 {
        self.start_s + self.t_total
    }

    fn at(&self, t: f64) -> Reference {
        let len = (self.to - self.from).norm();
        if len == 0.0 {
            return Reference {
                pos: self.to,
                vel: Vector3::zeros(),
                acc: Vector3::zeros(),
            };
        }
        let dir = (self.to - self.from) / len;
        let tau = (t - self.start_s).clamp(0.0, self.t_total);
        let (a, v, ta, tt) = (ACCEL_MPS2, self.speed, self.t_acc, self.t_total);
        let (s, sd, sdd) = if t < self.start_s || t >= self.end_s() {
            (if t < self.start_s { 0.0 } else { len }, 0.0, 0.0)
        } else if tau < ta {
            (0.5 * a * tau * tau, a * tau, a)
        } else if tau < tt - ta {
            (0.5 * a * ta * ta + v * (tau - ta), v, 0.0)
        } else {
            let r = tt - tau;
            (len - 0.5 * a * r * r, a * r, -a)
        };
        Reference {
            pos: self.from + dir * s,
            vel: dir * sd,
            acc: dir * sdd,
        }
    }
}

/// The mission, timed from the take-off instant.
#[derive(Debug, Clone)]
pub struct Mission {
    segments: Vec<Segment>,
    climb_end_s: f64,
    end_s: f64,
    kind: MissionKind,
    start_point: Vector3<f64>,
}

impl Mission {
    /// Build the mission from `[mission]`, starting at ground point `origin` (NED, z = 0).
    pub fn new(cfg: &MissionConfig, origin: Vector3<f64>) -> Self {
        let top = origin + Vector3::new(0.0, 0.0, -cfg.altitude_m);
        let climb = Segment::new(origin, top, 0.0, CLIMB_MPS);
        let mut segments = vec![climb];
        let climb_end_s = climb.end_s();
        if cfg.kind == MissionKind::Square {
            let s = cfg.side_m;
            let corners = [
                top + Vector3::new(s, 0.0, 0.0),
                top + Vector3::new(s, s, 0.0),
                top + Vector3::new(0.0, s, 0.0),
                top,
            ];
            let mut from = top;
            let mut t = climb_end_s + PAUSE_S;
            for c in corners {
                let seg = Segment::new(from, c, t, cfg.speed_mps);
                t = seg.end_s();
                from = c;
                segments.push(seg);
            }
        }
        let end_s = segments.last().map_or(0.0, Segment::end_s);
        Self {
            segments,
            climb_end_s,
            end_s,
            kind: cfg.kind,
            start_point: top,
        }
    }

    /// Reference at `t` seconds after take-off.
    pub fn reference(&self, t: f64) -> Reference {
        let seg = self
            .segments
            .iter()
            .rev()
            .find(|s| t >= s.start_s)
            .unwrap_or(&self.segments[0]);
        seg.at(t)
    }

    /// End of the climb, s after take-off.
    pub fn climb_end_s(&self) -> f64 {
        self.climb_end_s
    }

    /// End of the last leg, s after take-off (the reference holds after it).
    pub fn end_s(&self) -> f64 {
        self.end_s
    }

    /// Point the square starts and ends at (above the take-off point at mission altitude).
    pub fn start_point(&self) -> Vector3<f64> {
        self.start_point
    }

    /// Square or hover.
    pub fn kind(&self) -> MissionKind {
        self.kind
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_square_visits_its_corners_and_returns_with_continuous_velocity() {
        let cfg = MissionConfig::default();
        let m = Mission::new(&cfg, Vector3::zeros());
        let top = Vector3::new(0.0, 0.0, -5.0);
        assert!((m.reference(m.climb_end_s()).pos - top).norm() < 1e-9);
        assert!((m.reference(m.end_s() + 5.0).pos - top).norm() < 1e-9);
        let mut prev = m.reference(0.0);
        let mut corners = 0;
        let mut t = 0.0;
        while t < m.end_s() + 1.0 {
            let r = m.reference(t);
            assert!(
                (r.vel - prev.vel).norm() < ACCEL_MPS2 * 1.5e-3 + 1e-9,
                "velocity jump at {t}"
            );
            assert!(r.vel.norm() <= cfg.speed_mps + 1e-9);
            for c in [
                Vector3::new(10.0, 0.0, -5.0),
                Vector3::new(10.0, 10.0, -5.0),
                Vector3::new(0.0, 10.0, -5.0),
            ] {
                if (r.pos - c).norm() < 1e-9 && (prev.pos - c).norm() > 1e-9 {
                    corners += 1;
                }
            }
            prev = r;
            t += 1e-3;
        }
        assert_eq!(corners, 3);
        assert!(
            m.end_s() <= 57.0,
            "the square fits a 60 s run after a 2 s take-off: {}",
            m.end_s()
        );
    }
}
