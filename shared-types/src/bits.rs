//! The small typed values packed into the samples' bytes: a set of motors, the fault kind the FDI
//! gives a declared motor, and the allocation law a command was flown with. Each is decoded here
//! once; no other crate shifts bits (docs/ARCHITECTURE.md §8).

use crate::MOTORS;
use core::fmt;

/// A set of motors, bit i for motor i + 1 (0-based indices in code, 1-based when printed).
/// The wire form of `HealthSample::fault_mask` and `CommandSample::motor_stop`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub struct MotorSet(u8);

impl MotorSet {
    /// No motor.
    pub const EMPTY: Self = Self(0);
    /// All four motors.
    pub const ALL: Self = Self(0b1111);

    /// From wire bits; `None` if a bit above motor 4 is set.
    pub const fn from_bits(bits: u8) -> Option<Self> {
        if bits & !Self::ALL.0 == 0 {
            Some(Self(bits))
        } else {
            None
        }
    }

    /// From wire bits, dropping bits above motor 4 (for samples already validated).
    pub const fn from_bits_truncate(bits: u8) -> Self {
        Self(bits & Self::ALL.0)
    }

    /// The wire bits.
    pub const fn bits(self) -> u8 {
        self.0
    }

    /// The set holding only motor `m` (0-based; an index past the last motor gives the empty set).
    pub const fn single(m: usize) -> Self {
        if m < MOTORS { Self(1 << m) } else { Self(0) }
    }

    /// True when motor `m` (0-based) is in the set.
    pub const fn contains(self, m: usize) -> bool {
        m < MOTORS && self.0 & (1 << m) != 0
    }

    /// The set with motor `m` added.
    pub const fn with(self, m: usize) -> Self {
        Self(self.0 | Self::single(m).0)
    }

    /// The set with motor `m` removed.
    pub const fn without(self, m: usize) -> Self {
        Self(self.0 & !Self::single(m).0)
    }

    /// Add motor `m`.
    pub fn insert(&mut self, m: usize) {
        *self = self.with(m);
    }

    /// Motors in either set.
    pub const fn union(self, o: Self) -> Self {
        Self(self.0 | o.0)
    }

    /// Motors of `self` not in `o`.
    pub const fn minus(self, o: Self) -> Self {
        Self(self.0 & !o.0)
    }

    /// Motors of `self` not in the set (the complement within the four).
    pub const fn complement(self) -> Self {
        Self(!self.0 & Self::ALL.0)
    }

    /// True when no motor is in the set.
    pub const fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// Number of motors in the set.
    pub const fn len(self) -> usize {
        self.0.count_ones() as usize
    }

    /// The lowest motor in the set (0-based).
    pub const fn first(self) -> Option<usize> {
        if self.0 == 0 {
            None
        } else {
            Some(self.0.trailing_zeros() as usize)
        }
    }

    /// The motors in the set, lowest first (0-based).
    pub fn iter(self) -> impl Iterator<Item = usize> {
        (0..MOTORS).filter(move |&m| self.contains(m))
    }
}

impl fmt::Display for MotorSet {
    /// `none`, or the 1-based motor numbers separated by commas (`1,3`).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.is_empty() {
            return f.write_str("none");
        }
        for (i, m) in self.iter().enumerate() {
            if i > 0 {
                f.write_str(",")?;
            }
            write!(f, "{}", m + 1)?;
        }
        Ok(())
    }
}

/// What the FDI says is wrong with a declared motor (two bits per motor in
/// `HealthSample::kind`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[repr(u8)]
pub enum FaultKind {
    /// Loss of effectiveness: a fraction of the thrust gone (thesis §2.2.1).
    #[default]
    Loss = 0,
    /// Total loss: the rotor gives (almost) nothing.
    Total = 1,
    /// Stuck: the rotor holds its speed whatever the command.
    Stuck = 2,
    /// Intermittent: the loss comes and goes.
    Intermittent = 3,
}

impl FaultKind {
    /// Every kind, in wire order.
    pub const ALL: [Self; 4] = [Self::Loss, Self::Total, Self::Stuck, Self::Intermittent];

    /// From the two wire bits (every value names a kind).
    pub const fn from_bits(b: u8) -> Self {
        match b & 3 {
            0 => Self::Loss,
            1 => Self::Total,
            2 => Self::Stuck,
            _ => Self::Intermittent,
        }
    }

    /// Name as in reports: `loss`, `total`, `stuck`, `intermittent`.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Loss => "loss",
            Self::Total => "total",
            Self::Stuck => "stuck",
            Self::Intermittent => "intermittent",
        }
    }
}

impl fmt::Display for FaultKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The fault kind of every motor, packed two bits per motor (bits 2i, 2i + 1 for motor i + 1):
/// the wire form of `HealthSample::kind`. Meaningful only for declared motors.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub struct FaultKinds(u8);

impl FaultKinds {
    /// From the wire byte (every byte is valid).
    pub const fn from_bits(b: u8) -> Self {
        Self(b)
    }

    /// The wire byte.
    pub const fn bits(self) -> u8 {
        self.0
    }

    /// Kind of motor `m` (0-based).
    pub const fn get(self, m: usize) -> FaultKind {
        if m < MOTORS {
            FaultKind::from_bits(self.0 >> (2 * m))
        } else {
            FaultKind::Loss
        }
    }

    /// The same with motor `m`'s kind set to `k`.
    pub const fn with(self, m: usize, k: FaultKind) -> Self {
        if m < MOTORS {
            Self((self.0 & !(3 << (2 * m))) | ((k as u8) << (2 * m)))
        } else {
            self
        }
    }

    /// Set motor `m`'s kind.
    pub fn set(&mut self, m: usize, k: FaultKind) {
        *self = self.with(m, k);
    }

    /// The motors of `among` whose kind is `k`.
    pub fn motors_of(self, k: FaultKind, among: MotorSet) -> MotorSet {
        among
            .iter()
            .filter(|&m| self.get(m) == k)
            .fold(MotorSet::EMPTY, MotorSet::with)
    }
}

/// The control law that flew a command (`CommandSample::fault_tolerant`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[repr(u8)]
pub enum AllocationMode {
    /// Nominal allocation (thesis eq. 3.8): no fault known, or no fresh health sample.
    #[default]
    Nominal = 0,
    /// The fault-tolerant allocation of eq. 4.27 (a weak or stuck motor compensated).
    FaultTolerant = 1,
    /// Relaxed hover on two rotors after a rotor was lost for good (heading given up).
    RelaxedHover = 2,
}

impl AllocationMode {
    /// Decode the wire byte; `None` for an unknown value (the sample is rejected).
    pub const fn from_u8(v: u8) -> Option<Self> {
        match v {
            0 => Some(Self::Nominal),
            1 => Some(Self::FaultTolerant),
            2 => Some(Self::RelaxedHover),
            _ => None,
        }
    }

    /// Name for logs and reports.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Nominal => "nominal",
            Self::FaultTolerant => "fault-tolerant",
            Self::RelaxedHover => "relaxed-hover",
        }
    }
}

/// What a change of the FDI's verdict is (monitor-proc's scorer records one per change).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DeclarationEvent {
    /// The motor was declared faulty.
    Declared,
    /// A declared motor's kind changed.
    Classified,
}

impl DeclarationEvent {
    /// As in report.json: `declared` or `classified`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Declared => "declared",
            Self::Classified => "classified",
        }
    }
}

/// What the FDI's verdict says anew from `before` to `now` (each the declared motors and their
/// kinds): the rising edge of a mask bit is [`DeclarationEvent::Declared`], a declared motor's
/// changed kind [`DeclarationEvent::Classified`]; lowest motor (0-based) first, at most one each.
/// The scorer, run.mcap, the ground station's STATUSTEXT and `fdi-proc --mavlink`'s messages all
/// read declarations this way.
pub fn verdict_changes(
    before: (MotorSet, FaultKinds),
    now: (MotorSet, FaultKinds),
) -> impl Iterator<Item = (usize, DeclarationEvent, FaultKind)> {
    let ((mask0, kinds0), (mask, kinds)) = (before, now);
    mask.iter().filter_map(move |m| {
        let event = if !mask0.contains(m) {
            DeclarationEvent::Declared
        } else if kinds.get(m) != kinds0.get(m) {
            DeclarationEvent::Classified
        } else {
            return None;
        };
        Some((m, event, kinds.get(m)))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn motor_sets_hold_the_motors_put_in_and_print_them_one_based() {
        let s = MotorSet::EMPTY.with(0).with(2);
        assert_eq!(s.bits(), 0b0101);
        assert!(s.contains(0) && s.contains(2) && !s.contains(1) && !s.contains(7));
        assert_eq!(s.iter().collect::<Vec<_>>(), vec![0, 2]);
        assert_eq!((s.len(), s.first()), (2, Some(0)));
        assert_eq!(s.to_string(), "1,3");
        assert_eq!(MotorSet::EMPTY.to_string(), "none");
        assert_eq!(s.complement().bits(), 0b1010);
        assert_eq!(s.without(0), MotorSet::single(2));
        assert_eq!(MotorSet::from_bits(0b1_0000), None);
        assert_eq!(MotorSet::from_bits_truncate(0xff), MotorSet::ALL);
        assert_eq!(MotorSet::single(4), MotorSet::EMPTY);
    }

    #[test]
    fn fault_kinds_pack_two_bits_per_motor() {
        let k = FaultKinds::default()
            .with(1, FaultKind::Stuck)
            .with(3, FaultKind::Intermittent);
        assert_eq!(k.bits(), 0b1100_1000);
        assert_eq!(k.get(1), FaultKind::Stuck);
        assert_eq!(k.get(3), FaultKind::Intermittent);
        assert_eq!(k.get(0), FaultKind::Loss);
        assert_eq!(k.with(1, FaultKind::Loss).get(1), FaultKind::Loss);
        assert_eq!(
            k.motors_of(FaultKind::Stuck, MotorSet::ALL),
            MotorSet::single(1)
        );
        for kind in FaultKind::ALL {
            assert_eq!(FaultKind::from_bits(kind as u8), kind);
        }
    }

    #[test]
    fn allocation_modes_round_trip_and_unknown_bytes_are_none() {
        for m in [
            AllocationMode::Nominal,
            AllocationMode::FaultTolerant,
            AllocationMode::RelaxedHover,
        ] {
            assert_eq!(AllocationMode::from_u8(m as u8), Some(m));
        }
        assert_eq!(AllocationMode::from_u8(3), None);
    }
}
