//! The contact reaction: what the supervisor does for a joint held back (a hand, an obstacle,
//! a person) instead of letting its controller wind up against it.
//!
//! **Detection.** A contact is a tracking error `|r - y|` (the reference the controller
//! sees against the measured angle) beyond `error_threshold` that persists for
//! `persistence` while the joint stays within `still_band` of where it was when the error
//! first passed the threshold. The signal is what every supervisor has whatever the actuator:
//! the reference and the measurement. The command sitting at its limit was not chosen: a held
//! joint's controller may not have reached its limit yet (that is when the force is still
//! small), and a free joint's command saturates in every large step. A free joint with a
//! large error moves (a step's joint leaves `still_band` within the valves' lag), so only a
//! joint that is held, or one that cannot move at all (a lost supply), trips.
//!
//! **Reaction (a compliant hold).** At the trip the controller starts afresh at the
//! measured angle (its integrator, its observer's disturbance estimate, everything it wound
//! up against the obstacle is dropped) and sees a reference that starts at the measured
//! angle, so the joint yields instead of pressing on. The command does not jump: the
//! difference between the last command and the fresh controller's becomes an offset added to
//! the controller's command, moved linearly over `release_time` to the command of the joint's
//! last free period (tracking within `lead`: the effort it needed before the obstacle, the
//! gravity an obstacle that carries the arm would otherwise drop; every controller with
//! integral action takes a constant offset as a disturbance it rejects), and to zero over
//! `release_time` once the rejoin is done; the controller is told its own share of what
//! reached the actuator (anti-windup). The reference the
//! controller sees then rejoins the true one at `rejoin_rate` (a rate-limited path, so a
//! freed joint moves at that speed, never thrown), never leading the measured angle by more
//! than `lead` (a joint that overtakes it is braked back to it, not followed); once it has
//! caught up, the controller sees the true reference again. A joint still held while it
//! rejoins keeps the seen reference at the lead; held there for `persistence` (within
//! `still_band`), it trips again: the obstacle is pressed with what the controller builds up
//! against an error of `lead` in one such cycle, not with its saturated effort, and the joint
//! follows as soon as the obstacle goes, from at most `lead` behind its seen reference.
//!
//! Beyond the paper (which has no supervisor); an option, `[safety] contact_reaction`
//! (off by default, `docs/safety.md`).

use crate::control::controller::Reference;
use crate::error::{check, ParamError};

/// The contact reaction's settings as given (the `[safety] contact_*` keys), before
/// validation by [`ContactParams::new`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactConfig {
    /// Tracking error beyond which a still joint counts as held, rad, in (0, π].
    pub error_threshold: f64,
    /// How long the error must persist with the joint still, s, in [T, 60].
    pub persistence: f64,
    /// How far the joint may move during `persistence` and still count as held, rad, in
    /// (0, π].
    pub still_band: f64,
    /// Largest lead of the reference the controller sees over the measured angle while it
    /// rejoins, rad, in (0, π].
    pub lead: f64,
    /// Speed at which the reference the controller sees rejoins the true one, rad/s, in
    /// (0, 100].
    pub rejoin_rate: f64,
    /// Time over which the effort wound up before the trip is released, s, in (0, 60].
    pub release_time: f64,
}

impl Default for ContactConfig {
    /// The values of `data/defaults.toml`'s `[safety] contact_*` keys.
    fn default() -> Self {
        ContactConfig { error_threshold: 0.1, persistence: 0.1, still_band: 0.02, lead: 0.02, rejoin_rate: 0.5, release_time: 0.2 }
    }
}

/// The validated contact reaction of one joint at period T (immutable).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactParams {
    config: ContactConfig,
    /// Periods of persistence: `round(persistence / T)`, at least 1.
    periods: u32,
    /// Reference change per period while rejoining, rad.
    rejoin_step: f64,
    /// Periods over which the offset is released, `release_time / T`.
    release_periods: f64,
}

/// The contact reaction's part of a supervisor's state.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ContactState {
    /// Consecutive periods with the error beyond the threshold and the joint still.
    pub count: u32,
    /// The reading when the error first passed the threshold (the still band's centre), rad.
    pub anchor: f64,
    /// Whether the controller sees the rejoining reference (`seen`) instead of the true one.
    pub yielding: bool,
    /// The reference position the controller sees while yielding, rad.
    pub seen: f64,
    /// Added to the controller's command (Pa or V): at a trip what keeps the command where it
    /// was, then moved linearly to `target` over `release_time`.
    pub offset: f64,
    /// Where the offset goes: while yielding the command of the joint's last free period
    /// (`free`, the effort it needed before the obstacle: gravity, the load), after the rejoin 0.
    pub target: f64,
    /// The offset's change per period.
    release_step: f64,
    /// The command of the last period in which the joint tracked within `lead` of its
    /// reference, unyielding (Pa or V).
    pub free: f64,
    /// Contacts detected so far.
    pub trips: u32,
}

impl ContactState {
    /// Forgets the contact (a reset), keeping the count of trips.
    pub fn clear(&mut self) {
        *self = ContactState { trips: self.trips, ..ContactState::default() };
    }
}

/// What the reaction decided for one period, before the controller steps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactStep {
    /// The reference the controller gets.
    pub reference: Reference,
    /// A contact was detected in this period: the controller must start afresh at the
    /// measured angle and the offset be set from its first command ([`ContactParams::tripped`]).
    pub trip: bool,
}

impl ContactParams {
    /// Checks each setting against the range its [`ContactConfig`] field states, at control
    /// period `period` (s, > 0).
    pub fn new(config: &ContactConfig, period: f64) -> Result<Self, ParamError> {
        let c = config;
        let pi = core::f64::consts::PI;
        check("contact_error_threshold", c.error_threshold, 0.0, pi, true, false)?;
        check("contact_persistence", c.persistence, period, 60.0, false, false)?;
        check("contact_still_band", c.still_band, 0.0, pi, true, false)?;
        check("contact_lead", c.lead, 0.0, pi, true, false)?;
        check("contact_rejoin_rate", c.rejoin_rate, 0.0, 100.0, true, false)?;
        check("contact_release_time", c.release_time, 0.0, 60.0, true, false)?;
        Ok(ContactParams {
            config: *c,
            periods: (libm::round(c.persistence / period) as u32).max(1),
            rejoin_step: c.rejoin_rate * period,
            release_periods: c.release_time / period,
        })
    }

    /// The settings.
    pub fn config(&self) -> &ContactConfig {
        &self.config
    }

    /// Periods of persistence before a trip.
    pub fn periods(&self) -> u32 {
        self.periods
    }

    /// Moves the offset towards `to` over `release_time` from where it is.
    fn release_towards(&self, s: &mut ContactState, to: f64) {
        s.target = to;
        s.release_step = (to - s.offset).abs() / self.release_periods;
    }

    /// One period at measured angle `y` (rad, plausible) against the true `reference`, the
    /// last command sent being `command`: moves the seen reference and the offset on, counts
    /// towards a trip. Returns the reference the controller gets.
    #[inline]
    pub fn step(&self, s: &mut ContactState, reference: &Reference, y: f64, command: f64) -> ContactStep {
        if s.offset != s.target {
            s.offset = if (s.target - s.offset).abs() <= s.release_step { s.target } else { s.offset + s.release_step.copysign(s.target - s.offset) };
        }
        let mut held = false;
        if s.yielding {
            let target = reference.position;
            if (target - s.seen).abs() <= self.rejoin_step {
                s.yielding = false;
                self.release_towards(s, 0.0);
            } else {
                // Towards the reference, never further ahead of the joint than the lead (a
                // joint that overtakes the seen reference is braked back to it, not followed).
                let ahead = (target - s.seen).signum();
                s.seen += self.rejoin_step * ahead;
                let lead = self.config.lead;
                held = (s.seen - y) * ahead > lead;
                if held {
                    s.seen = y + lead * ahead;
                }
            }
        } else if (reference.position - y).abs() <= self.config.lead {
            s.free = command;
        }
        let seen = if s.yielding {
            let velocity = if held { 0.0 } else { self.config.rejoin_rate.copysign(reference.position - s.seen) };
            Reference { position: s.seen, velocity, acceleration: 0.0 }
        } else {
            *reference
        };
        let beyond = if s.yielding { held } else { (seen.position - y).abs() > self.config.error_threshold };
        if beyond {
            if s.count == 0 || (y - s.anchor).abs() > self.config.still_band {
                s.anchor = y;
                s.count = 1;
            } else {
                s.count += 1;
            }
        } else {
            s.count = 0;
        }
        if s.count >= self.periods {
            s.count = 0;
            s.trips = s.trips.wrapping_add(1);
            s.yielding = true;
            s.seen = y;
            return ContactStep { reference: Reference::hold(y), trip: true };
        }
        ContactStep { reference: seen, trip: false }
    }

    /// After a trip: the offset that keeps the command where it was (`last` - the fresh
    /// controller's `first` command), moved to the last free command over `release_time`.
    #[inline]
    pub fn tripped(&self, s: &mut ContactState, last: f64, first: f64) {
        let offset = last - first;
        s.offset = if offset.is_finite() { offset } else { 0.0 };
        self.release_towards(s, s.free);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const T: f64 = 1e-3;

    /// Threshold 0.1 rad, persistence 0.1 s (100 periods), still band 0.02 rad, rejoin at
    /// 0.5 rad/s (0.5 mrad per period), release over 0.2 s (200 periods).
    fn params() -> ContactParams {
        ContactParams::new(&ContactConfig::default(), T).unwrap()
    }

    /// A joint held at 0 while the reference stands at 0.3 rad: the error (0.3) is beyond
    /// the threshold from the first period, so the 100th period trips, not the 99th; the
    /// trip hands the controller a hold at the measured angle.
    #[test]
    fn a_held_joint_trips_after_exactly_the_persistence() {
        let p = params();
        assert_eq!(p.periods(), 100);
        let mut s = ContactState::default();
        let r = Reference::hold(0.3);
        for k in 1..100 {
            let out = p.step(&mut s, &r, 0.0, 0.0);
            assert!(!out.trip, "period {k}");
            assert_eq!((out.reference, s.count), (r, k));
        }
        let out = p.step(&mut s, &r, 0.0, 0.0);
        assert!(out.trip);
        assert_eq!((out.reference, s.yielding, s.seen, s.trips, s.count), (Reference::hold(0.0), true, 0.0, 1, 0));
    }

    /// Creeping within the still band (0.019 rad over the count) still trips after 100
    /// periods; a joint that leaves the band (0.021 rad from the anchor) starts the count
    /// again from its new reading.
    #[test]
    fn the_still_band_is_measured_from_the_first_reading_beyond_the_threshold() {
        let p = params();
        let r = Reference::hold(0.5);
        let mut s = ContactState::default();
        let trips: Vec<bool> = (0..100).map(|k| p.step(&mut s, &r, 0.019 * k as f64 / 99.0, 0.0).trip).collect();
        assert_eq!(trips.iter().position(|t| *t), Some(99));
        let mut s = ContactState::default();
        for _ in 0..60 {
            p.step(&mut s, &r, 0.0, 0.0);
        }
        assert!(!p.step(&mut s, &r, 0.021, 0.0).trip);
        assert_eq!((s.count, s.anchor), (1, 0.021));
        for _ in 0..98 {
            assert!(!p.step(&mut s, &r, 0.021, 0.0).trip);
        }
        assert!(p.step(&mut s, &r, 0.021, 0.0).trip);
    }

    /// A free joint never trips: an error of exactly the threshold does not count, and a
    /// large error of a joint that moves (a step's 0.5 rad closed at 0.5 rad/s: it leaves
    /// the still band every 40 periods) never reaches 100 periods.
    #[test]
    fn a_free_joint_never_trips() {
        let p = params();
        let mut s = ContactState::default();
        for _ in 0..10_000 {
            assert!(!p.step(&mut s, &Reference::hold(0.1), 0.0, 0.0).trip);
        }
        assert_eq!(s.count, 0);
        let mut s = ContactState::default();
        for k in 0..1000 {
            let y = 5e-4 * k as f64;
            let out = p.step(&mut s, &Reference::hold(0.5), y, 0.0);
            assert!(!out.trip && s.count <= 41, "period {k}: count {}", s.count);
        }
        assert_eq!(s.trips, 0);
    }

    /// After a trip the seen reference moves from the measured angle to the true one at
    /// 0.5 mrad per period with velocity 0.5 rad/s towards it, and hands back the true
    /// reference once within one step: 0.3 rad takes 600 periods. The offset of 1000 (Pa)
    /// falls by 5 a period, to 0 after 200.
    #[test]
    fn the_reference_rejoins_at_the_rate_and_the_offset_is_released_linearly() {
        let p = params();
        let r = Reference::hold(0.3);
        let mut s = ContactState { yielding: true, seen: 0.0, ..ContactState::default() };
        p.tripped(&mut s, 1500.0, 500.0);
        assert_eq!(s.offset, 1000.0);
        // The joint follows the seen reference, so no new trip.
        let mut y = 0.0;
        for k in 1..=599 {
            let out = p.step(&mut s, &r, y, 0.0);
            assert!(!out.trip);
            assert!((out.reference.position - 5e-4 * k as f64).abs() < 1e-12, "period {k}");
            assert_eq!((out.reference.velocity, out.reference.acceleration), (0.5, 0.0));
            let expected = (1000.0 - 5.0 * k as f64).max(0.0);
            assert!((s.offset - expected).abs() < 1e-9, "period {k}: {}", s.offset);
            y = out.reference.position;
        }
        let out = p.step(&mut s, &r, y, 0.0);
        assert_eq!((out.reference, s.yielding, s.offset), (r, false, 0.0));
        // Downwards the velocity is negative.
        let mut s = ContactState { yielding: true, seen: 0.0, ..ContactState::default() };
        assert_eq!(p.step(&mut s, &Reference::hold(-0.3), 0.0, 0.0).reference.velocity, -0.5);
    }

    /// While rejoining, the seen reference leads a held joint by at most `lead`, and a joint
    /// held at the lead trips again after the persistence. At T = 2⁻¹⁰ s, 0.5 rad/s (2⁻¹¹ rad
    /// per period, exact in binary) and a lead of 2⁻⁶ rad the seen reference reaches the lead
    /// in exactly 32 periods (not held: the lead itself is allowed), is held from the 33rd on
    /// (velocity 0), and the 100th held period (the 132nd) trips.
    #[test]
    fn a_joint_held_while_rejoining_stays_at_the_lead_and_trips_again() {
        let t = 1.0 / 1024.0;
        let cfg = ContactConfig { lead: 1.0 / 64.0, persistence: 100.0 * t, ..ContactConfig::default() };
        let p = ContactParams::new(&cfg, t).unwrap();
        let r = Reference::hold(0.3);
        let mut s = ContactState { yielding: true, seen: 0.0, ..ContactState::default() };
        for k in 1..=131u32 {
            let out = p.step(&mut s, &r, 0.0, 0.0);
            assert!(!out.trip, "period {k}");
            let expected = (k as f64 / 2048.0).min(1.0 / 64.0);
            assert_eq!(out.reference.position, expected, "period {k}");
            assert_eq!(out.reference.velocity, if k <= 32 { 0.5 } else { 0.0 }, "period {k}");
            assert_eq!(s.count, k.saturating_sub(32), "period {k}");
        }
        let out = p.step(&mut s, &r, 0.0, 0.0);
        assert!(out.trip);
        assert_eq!((out.reference, s.seen, s.trips), (Reference::hold(0.0), 0.0, 1));
        // A joint pushed back (the obstacle moves it away) drags the seen reference with it;
        // one that overtakes it (thrown towards the reference) does not.
        let mut s = ContactState { yielding: true, seen: 0.0, ..ContactState::default() };
        assert_eq!(p.step(&mut s, &r, -0.5, 0.0).reference.position, -0.5 + 1.0 / 64.0);
        let mut s = ContactState { yielding: true, seen: 0.0, ..ContactState::default() };
        assert_eq!(p.step(&mut s, &r, 0.2, 0.0).reference.position, 1.0 / 2048.0);
    }

    /// A non-finite offset (a controller's NaN first command) becomes 0, not a latched NaN.
    #[test]
    fn a_non_finite_offset_is_dropped() {
        let p = params();
        let mut s = ContactState::default();
        p.tripped(&mut s, 1.0, f64::NAN);
        assert_eq!((s.offset, s.release_step), (0.0, 0.0));
    }

    /// Every setting out of its range is refused by name; the persistence is at least one
    /// period.
    #[test]
    fn invalid_settings_are_refused_by_name() {
        let c = ContactConfig::default();
        for (name, cfg) in [
            ("contact_error_threshold", ContactConfig { error_threshold: 0.0, ..c }),
            ("contact_error_threshold", ContactConfig { error_threshold: f64::NAN, ..c }),
            ("contact_persistence", ContactConfig { persistence: 0.5e-3, ..c }),
            ("contact_persistence", ContactConfig { persistence: 61.0, ..c }),
            ("contact_still_band", ContactConfig { still_band: -1.0, ..c }),
            ("contact_lead", ContactConfig { lead: 0.0, ..c }),
            ("contact_rejoin_rate", ContactConfig { rejoin_rate: f64::INFINITY, ..c }),
            ("contact_release_time", ContactConfig { release_time: 0.0, ..c }),
        ] {
            assert_eq!(ContactParams::new(&cfg, T).unwrap_err().name, name);
        }
        assert_eq!(ContactParams::new(&ContactConfig { persistence: T, ..c }, T).unwrap().periods(), 1);
        assert_eq!(params().config(), &c);
    }

    proptest! {
        /// Any readings, a reference standing anywhere: while yielding the seen reference never moves by more
        /// than the rejoin step plus the joint's own move in a period, never leads the reading
        /// towards the reference by more than the lead (a trip puts it at the reading: no jump of the joint's target
        /// away from the joint), and the offset never grows and stays finite.
        #[test]
        fn the_seen_reference_never_jumps_while_rejoining(
            ys in prop::collection::vec(-1.0f64..1.0, 1..600),
            target in -1.0f64..1.0,
            start in -1e5f64..1e5,
        ) {
            let p = params();
            let mut s = ContactState::default();
            p.tripped(&mut s, start, 0.0);
            s.yielding = true;
            let mut seen = s.seen;
            let mut offset = s.offset.abs();
            let mut last = s.seen;
            let r = Reference::hold(target);
            for y in ys.iter() {
                let was = s.yielding;
                let out = p.step(&mut s, &r, *y, 0.0);
                prop_assert!(out.reference.position.is_finite() && s.offset.is_finite());
                prop_assert!(s.offset.abs() <= offset);
                if out.trip {
                    prop_assert_eq!(out.reference.position, *y);
                } else if was {
                    prop_assert!((out.reference.position - seen).abs() <= 5e-4 + (y - last).abs() + 1e-12);
                    if s.yielding {
                        let ahead = (r.position - seen).signum();
                        prop_assert!((out.reference.position - y) * ahead <= 0.02 + 1e-12);
                    }
                }
                seen = out.reference.position;
                last = *y;
                offset = s.offset.abs();
            }
        }
    }
}
