//! A stream's samples must prove they belong to it before they may touch any state
//! (docs/ARCHITECTURE.md §10): each consumer checks, besides the sample's own content
//! (`validate`), that its tick is the next one expected — not a duplicate, not one from the past,
//! not one the producer cannot have written yet, not one far beyond the next — and that its stamp
//! is later than the previous one. A sample that fails is counted by reason and dropped; it moves
//! no ring, no latest-tick marker, no filter.
//!
//! **Gaps.** A realtime consumer that falls behind loses samples (its queue refuses new ones
//! while full). A jump of at most [`WINDOW`] ticks is taken as such a loss and counted. A longer
//! jump is taken only when the clock of the ticks says that much time has passed (a consumer
//! stalled for seconds resumes on the producer's present; the clock of a tick is the stamp of
//! its sensor sample, which answers carry), or when [`RESYNC_RUN`] samples in a row continue
//! the new sequence; a lone sample far ahead — forged, or from another run — is refused
//! ([`Reject::FarFuture`]).

use crate::TICK_NS;
use crate::samples::SampleRejection;

/// Largest jump ahead taken without question, ticks (a flight queue's depth).
pub const WINDOW: u64 = crate::transport::FLIGHT_BUFFER as u64;
/// Consecutive samples that continue a far jump, after which the stream is taken to have moved
/// on (when its tick clock cannot tell).
pub const RESYNC_RUN: u32 = 8;

/// Why a received sample was dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reject {
    /// Written by a different layout.
    LayoutVersion,
    /// A field is NaN or infinite.
    NonFinite,
    /// A field is finite but physically impossible.
    Impossible(&'static str),
    /// The tick was already taken.
    Duplicate,
    /// The tick is before the last one taken.
    Past,
    /// The tick is after anything the producer can have written (a command answering a sensor
    /// sample not yet published).
    Future,
    /// The tick is far beyond the next one and the stamps do not say that much time passed.
    FarFuture,
    /// The stamp is not after the previous sample's.
    StampNotAfter,
}

impl From<SampleRejection> for Reject {
    fn from(r: SampleRejection) -> Self {
        match r {
            SampleRejection::LayoutVersion => Self::LayoutVersion,
            SampleRejection::NonFinite => Self::NonFinite,
            SampleRejection::Impossible(f) => Self::Impossible(f),
        }
    }
}

/// Rejected samples by reason (saturating counters: nothing wraps).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub struct Rejections {
    /// Wrong layout version.
    pub layout_version: u64,
    /// NaN or infinite values.
    pub non_finite: u64,
    /// Physically impossible values.
    pub impossible: u64,
    /// Ticks already taken.
    pub duplicate: u64,
    /// Ticks from the past.
    pub past: u64,
    /// Ticks the producer cannot have written yet.
    pub future: u64,
    /// Ticks far ahead without the time for them.
    pub far_future: u64,
    /// Stamps not after the previous one.
    pub stamp_not_after: u64,
}

impl Rejections {
    /// Count one rejection.
    pub fn count(&mut self, r: Reject) {
        let c = match r {
            Reject::LayoutVersion => &mut self.layout_version,
            Reject::NonFinite => &mut self.non_finite,
            Reject::Impossible(_) => &mut self.impossible,
            Reject::Duplicate => &mut self.duplicate,
            Reject::Past => &mut self.past,
            Reject::Future => &mut self.future,
            Reject::FarFuture => &mut self.far_future,
            Reject::StampNotAfter => &mut self.stamp_not_after,
        };
        *c = c.saturating_add(1);
    }

    /// All reasons together.
    pub fn total(&self) -> u64 {
        [
            self.layout_version,
            self.non_finite,
            self.impossible,
            self.duplicate,
            self.past,
            self.future,
            self.far_future,
            self.stamp_not_after,
        ]
        .iter()
        .fold(0u64, |a, b| a.saturating_add(*b))
    }

    /// The sum of two tallies.
    pub fn plus(&self, o: &Self) -> Self {
        Self {
            layout_version: self.layout_version.saturating_add(o.layout_version),
            non_finite: self.non_finite.saturating_add(o.non_finite),
            impossible: self.impossible.saturating_add(o.impossible),
            duplicate: self.duplicate.saturating_add(o.duplicate),
            past: self.past.saturating_add(o.past),
            future: self.future.saturating_add(o.future),
            far_future: self.far_future.saturating_add(o.far_future),
            stamp_not_after: self.stamp_not_after.saturating_add(o.stamp_not_after),
        }
    }
}

/// A sample that was taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Accept {
    /// The next tick, or the first.
    Next,
    /// After a gap of `lost` ticks.
    AfterGap {
        /// Ticks skipped.
        lost: u64,
    },
}

/// The sequence state of one stream at one consumer.
#[derive(Debug, Clone, Copy, Default)]
pub struct Sequence {
    last_tick: Option<u64>,
    last_stamp: u64,
    last_tick_stamp: u64,
    /// A far jump being followed: the tick expected next on it and how many continued it.
    pending: Option<(u64, u32)>,
}

impl Sequence {
    /// Check a sample of `tick` published at `stamp_ns` (0: no stamp, in-process); `newest` is
    /// the newest tick the producer can have written, if the consumer knows it (a command cannot
    /// answer a sensor sample not yet published). The tick's own clock is taken to be the
    /// publication stamp (true of sensor samples; see [`Sequence::check_answer`]). On success
    /// the sample is taken and the state moves; on failure nothing changes but the following of
    /// a far jump.
    pub fn check(
        &mut self,
        tick: u64,
        stamp_ns: u64,
        newest: Option<u64>,
    ) -> Result<Accept, Reject> {
        self.check_answer(tick, stamp_ns, stamp_ns, newest)
    }

    /// [`Sequence::check`] for a sample that answers sensor sample `tick`: `tick_stamp_ns` is
    /// that sensor sample's stamp (the tick's clock), `stamp_ns` the answer's own publication.
    pub fn check_answer(
        &mut self,
        tick: u64,
        tick_stamp_ns: u64,
        stamp_ns: u64,
        newest: Option<u64>,
    ) -> Result<Accept, Reject> {
        if newest.is_some_and(|n| tick > n) {
            return Err(Reject::Future);
        }
        let accept = match self.last_tick {
            None => Accept::Next,
            Some(last) if tick == last => return Err(Reject::Duplicate),
            Some(last) if tick < last => return Err(Reject::Past),
            Some(last) if tick == last + 1 => Accept::Next,
            Some(last) => {
                let lost = tick - last - 1;
                if lost >= WINDOW && !self.time_for(lost, tick_stamp_ns) && !self.run_of(tick) {
                    return Err(Reject::FarFuture);
                }
                Accept::AfterGap { lost }
            }
        };
        if stamp_ns != 0 && self.last_stamp != 0 && stamp_ns <= self.last_stamp {
            return Err(Reject::StampNotAfter);
        }
        self.last_tick = Some(tick);
        self.pending = None;
        if stamp_ns != 0 {
            self.last_stamp = stamp_ns;
        }
        if tick_stamp_ns != 0 {
            self.last_tick_stamp = tick_stamp_ns;
        }
        Ok(accept)
    }

    /// Whether the tick clock says at least half the time of `lost` ticks beyond the window
    /// passed.
    fn time_for(&self, lost: u64, tick_stamp_ns: u64) -> bool {
        let last = self.last_tick_stamp;
        if tick_stamp_ns == 0 || last == 0 || tick_stamp_ns <= last {
            return false;
        }
        let needed = (lost - WINDOW).saturating_mul(TICK_NS / 2);
        tick_stamp_ns - last >= needed
    }

    /// Follow a far jump: true once [`RESYNC_RUN`] samples in a row continued it.
    fn run_of(&mut self, tick: u64) -> bool {
        let n = match self.pending {
            Some((next, n)) if next == tick => n + 1,
            _ => 1,
        };
        self.pending = Some((tick + 1, n));
        n >= RESYNC_RUN
    }

    /// The last tick taken.
    pub fn last_tick(&self) -> Option<u64> {
        self.last_tick
    }

    /// Forget the stream's past (a consumer that starts over).
    pub fn reset(&mut self) {
        *self = Self::default();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_next_tick_and_small_gaps_are_taken_duplicates_and_the_past_are_not() {
        let mut s = Sequence::default();
        assert_eq!(s.check(10, 1000, None), Ok(Accept::Next));
        assert_eq!(s.check(11, 2000, None), Ok(Accept::Next));
        assert_eq!(s.check(11, 3000, None), Err(Reject::Duplicate));
        assert_eq!(s.check(5, 4000, None), Err(Reject::Past));
        assert_eq!(s.check(15, 5000, None), Ok(Accept::AfterGap { lost: 3 }));
        assert_eq!(s.check(16, 5000, None), Err(Reject::StampNotAfter));
        assert_eq!(s.last_tick(), Some(15), "a rejected sample moves nothing");
        assert_eq!(s.check(17, 6000, Some(16)), Err(Reject::Future));
    }

    #[test]
    fn a_far_jump_needs_the_time_for_it() {
        let mut s = Sequence::default();
        let t0 = 1_000_000_000;
        s.check(100, t0, None).unwrap();
        // 5,000 ticks ahead stamped 1 ms later: forged.
        assert_eq!(s.check(5_100, t0 + TICK_NS, None), Err(Reject::FarFuture));
        // The next real sample is still taken.
        assert_eq!(s.check(101, t0 + TICK_NS, None), Ok(Accept::Next));
        // After a real 3 s stall the producer is 3,000 ticks on, and so is its clock.
        assert_eq!(
            s.check(3_101, t0 + 3_001 * TICK_NS, None),
            Ok(Accept::AfterGap { lost: 2_999 })
        );
    }

    #[test]
    fn a_far_jump_is_taken_once_the_stream_continues_it() {
        let mut s = Sequence::default();
        s.check(100, 0, None).unwrap();
        for k in 0..RESYNC_RUN - 1 {
            assert_eq!(
                s.check(9_000 + u64::from(k), 0, None),
                Err(Reject::FarFuture)
            );
        }
        let t = 9_000 + u64::from(RESYNC_RUN - 1);
        assert!(matches!(s.check(t, 0, None), Ok(Accept::AfterGap { .. })));
        assert_eq!(s.check(t + 1, 0, None), Ok(Accept::Next));
    }

    #[test]
    fn an_answer_jumps_by_the_clock_of_its_ticks() {
        let mut s = Sequence::default();
        let t0 = 1_000_000_000;
        s.check_answer(100, t0, t0 + 50_000, None).unwrap();
        // A stalled FDI's answers: published 1 ms apart, their sensor samples 3 s apart.
        assert!(matches!(
            s.check_answer(3_100, t0 + 3_000 * TICK_NS, t0 + 3_001 * TICK_NS, None),
            Ok(Accept::AfterGap { .. })
        ));
    }

    #[test]
    fn counters_saturate_and_add_up() {
        let mut r = Rejections {
            duplicate: u64::MAX,
            ..Rejections::default()
        };
        r.count(Reject::Duplicate);
        r.count(Reject::Past);
        assert_eq!(r.duplicate, u64::MAX);
        assert_eq!(r.total(), u64::MAX);
        assert_eq!(r.plus(&r).past, 2);
    }
}
