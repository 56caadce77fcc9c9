//! Which site serves a vehicle: the track record sites share (owner, lease, estimate), a site's score for a vehicle, and the rule that creates, renews, hands over and takes over ownership — pure, times passed in (µs of Unix time).
//!
//! The shell keeps one [`TrackRecord`] per vehicle in a shared key-value
//! store whose writes are compare-and-swap on the key's revision (NATS
//! JetStream KV), so of two sites writing on the same revision exactly one
//! succeeds. This module decides *what* to write and *when a site may
//! serve*; it never talks to the store.
//!
//! - **Renew**: the owner rewrites its record every `renew_us` with a lease
//!   `lease_us` ahead and its latest estimate (what another site needs to
//!   start warm).
//! - **Handover** (make-before-break): a site that tracks the vehicle and
//!   whose score beats the owner's by `margin_db` for `hold_us` claims the
//!   record with `serve_from_us = now + switch_us`; the old owner serves up
//!   to that instant and the new one from it, so no block is served twice
//!   and the gap is at most the blocks' phase difference.
//! - **Takeover**: a lease not renewed (owner crashed, cut off from the
//!   store) is claimed `grace_us` after it lapsed — later by a site with a
//!   worse score, so the best site usually claims first — and the claimer
//!   serves at once: the old owner stopped serving at the lease's end.
//! - **Serving**: a site serves only inside a window it holds in the store:
//!   from its `serve_from_us` until its lease ends (or, after a handover,
//!   until the new owner's `serve_from_us`). A site cut off from the store
//!   cannot renew, so it stops when its lease lapses, before anyone else
//!   may claim.
use serde::{Deserialize, Serialize};

/// Version of the record's JSON (`docs/bus.md`).
pub const RECORD_SCHEMA: u32 = 1;

/// The handover rule's tunables.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HandoverParams {
    /// How long a lease lasts after each renewal (µs).
    pub lease_us: u64,
    /// How often the owner renews (µs): ≥ 10 Hz.
    pub renew_us: u64,
    /// A candidate must beat the owner's score by this much (dB)…
    pub margin_db: f64,
    /// …for this long (µs) before it claims.
    pub hold_us: u64,
    /// Lead time of a handover: the new owner serves from claim + this (µs),
    /// long enough for the old owner to see the new revision.
    pub switch_us: u64,
    /// After a lease lapses, the best site waits this long before it claims
    /// (µs); a site whose score is 10 dB worse waits one more grace.
    pub grace_us: u64,
}

impl Default for HandoverParams {
    fn default() -> Self {
        HandoverParams { lease_us: 500_000, renew_us: 100_000, margin_db: 1.0, hold_us: 500_000, switch_us: 50_000, grace_us: 100_000 }
    }
}

impl HandoverParams {
    /// Why the tunables cannot work, if they cannot.
    pub fn validate(&self) -> Result<(), String> {
        if self.renew_us == 0 || self.renew_us > 100_000 {
            return Err(format!("renew period {} ms: must be in (0, 100] ms (the record is written at ≥ 10 Hz)", self.renew_us / 1000));
        }
        if self.lease_us < 3 * self.renew_us {
            return Err(format!("lease {} ms: must be at least three renew periods ({} ms)", self.lease_us / 1000, 3 * self.renew_us / 1000));
        }
        if !(self.margin_db.is_finite() && self.margin_db >= 0.0) {
            return Err(format!("margin {} dB: must be ≥ 0", self.margin_db));
        }
        if self.switch_us == 0 || self.switch_us >= self.lease_us {
            return Err(format!("switch time {} ms: must be > 0 and shorter than the lease", self.switch_us / 1000));
        }
        Ok(())
    }
}

/// The owner's latest estimate of the vehicle, in frames every site shares
/// (geodetic position, local-level NED velocity), with its time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SharedEstimate {
    /// When the estimate holds (µs of Unix time).
    pub t_unix_us: u64,
    pub lat_deg: f64,
    pub lon_deg: f64,
    /// Altitude above the ellipsoid's reference (as GLOBAL_POSITION_INT's alt, m).
    pub alt_m: f64,
    /// Velocity in the vehicle's local north-east-down frame (m/s).
    pub vel_ned_mps: [f64; 3],
    /// 1σ of the position (m): the owner's beam-refined estimate, or GPS's.
    pub pos_sigma_m: f64,
    /// The owner's direction to the vehicle from its own site (deg) and the
    /// 1σ angle of its estimate (deg; `None`: the prediction's).
    pub bearing_deg: f64,
    pub elevation_deg: f64,
    pub angle_std_deg: Option<f64>,
    /// The owner's expected gain of its data beam.
    pub gain_pred: f64,
}

/// One vehicle's record in the shared store.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrackRecord {
    pub schema: u32,
    /// The site that owns (serves) the vehicle.
    pub owner: String,
    /// Ownership changes so far (+1 at every claim).
    pub term: u64,
    /// The owner serves from here (µs of Unix time)…
    pub serve_from_us: u64,
    /// …until its lease ends, unless renewed.
    pub lease_until_us: u64,
    /// The owner's score for the vehicle (dB, [`score_db`]) at the last write.
    pub score_db: f64,
    /// When the owner wrote this (µs).
    pub updated_us: u64,
    pub estimate: SharedEstimate,
}

/// A site's score for a vehicle: the predicted SNR of its data beam relative
/// to a UAV on boresight at 1 km (dB) — the expected gain (element pattern
/// and beam error included) over free-space loss. `None` when the site
/// cannot serve it (outside its field of view, no gain).
pub fn score_db(range_m: f64, gain_pred: f64, in_view: bool) -> Option<f64> {
    // NaN fails both `> 0` tests: no score.
    let positive = |x: f64| x > 0.0 && x.is_finite();
    if !in_view || !positive(gain_pred) || !positive(range_m) {
        return None;
    }
    Some(10.0 * gain_pred.log10() - 20.0 * (range_m / 1000.0).log10())
}

/// What this site knows of a vehicle it tracks now.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    /// Its score (`None`: it cannot serve the vehicle).
    pub score_db: Option<f64>,
    pub estimate: SharedEstimate,
}

/// Per-vehicle state of the rule at one site (explicit, like a filter's).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Candidacy {
    /// Since when this site's score has beaten the owner's by the margin.
    pub better_since_us: Option<u64>,
    /// The last write this site made (µs): renewals are spaced by `renew_us`.
    pub last_write_us: Option<u64>,
}

/// What to write to the store (the shell does it by compare-and-swap).
#[derive(Debug, Clone, PartialEq)]
pub enum Action {
    /// Nothing.
    Stand,
    /// No record yet: create it (fails if another site created it first).
    Create(TrackRecord),
    /// Replace the record at `revision` (fails if it changed since).
    Update { record: TrackRecord, revision: u64, kind: Claim },
}

/// Why a record is written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Claim {
    /// The owner renews its lease and estimate.
    Renew,
    /// A better site takes over from a live owner.
    Handover,
    /// The owner's lease lapsed.
    Takeover,
}

/// The delay after a lapsed lease before this site claims (µs): a grace,
/// plus a grace per 10 dB its score lags 20 dB (a UAV 100 m out on
/// boresight), at most three more.
pub fn takeover_delay_us(score_db: f64, p: &HandoverParams) -> u64 {
    let lag = ((20.0 - score_db) / 10.0).clamp(0.0, 3.0);
    p.grace_us + (lag * p.grace_us as f64) as u64
}

/// The rule at one site, one vehicle, one instant: `current` is the record
/// in the store with its revision (`None`: no record), `me` this site.
pub fn decide(me: &str, now_us: u64, mine: &Candidate, current: Option<(&TrackRecord, u64)>, st: &mut Candidacy, p: &HandoverParams) -> Action {
    let record = |owner_term: u64, serve_from_us: u64, score: f64| TrackRecord {
        schema: RECORD_SCHEMA,
        owner: me.to_string(),
        term: owner_term,
        serve_from_us,
        lease_until_us: now_us + p.lease_us,
        score_db: score,
        updated_us: now_us,
        estimate: mine.estimate,
    };
    let Some((rec, revision)) = current else {
        st.better_since_us = None;
        return match mine.score_db {
            Some(s) => {
                st.last_write_us = Some(now_us);
                Action::Create(record(1, now_us, s))
            }
            None => Action::Stand,
        };
    };
    if rec.owner == me {
        st.better_since_us = None;
        // The owner renews while it can serve; one that lost the vehicle
        // lets the lease lapse (a better site has normally claimed it).
        let due = st.last_write_us.is_none_or(|t| now_us >= t + p.renew_us);
        return match mine.score_db {
            Some(s) if due && now_us < rec.lease_until_us => {
                st.last_write_us = Some(now_us);
                let mut r = record(rec.term, rec.serve_from_us, s);
                r.lease_until_us = r.lease_until_us.max(rec.lease_until_us);
                Action::Update { record: r, revision, kind: Claim::Renew }
            }
            // Our own lease lapsed (we were cut off): claim again like anyone.
            Some(s) if now_us >= rec.lease_until_us + takeover_delay_us(s, p) => {
                st.last_write_us = Some(now_us);
                Action::Update { record: record(rec.term + 1, now_us, s), revision, kind: Claim::Takeover }
            }
            _ => Action::Stand,
        };
    }
    let Some(s) = mine.score_db else {
        st.better_since_us = None;
        return Action::Stand;
    };
    if now_us >= rec.lease_until_us {
        st.better_since_us = None;
        if now_us >= rec.lease_until_us + takeover_delay_us(s, p) {
            st.last_write_us = Some(now_us);
            return Action::Update { record: record(rec.term + 1, now_us, s), revision, kind: Claim::Takeover };
        }
        return Action::Stand;
    }
    if s > rec.score_db + p.margin_db {
        let since = *st.better_since_us.get_or_insert(now_us);
        if now_us >= since + p.hold_us {
            st.better_since_us = None;
            st.last_write_us = Some(now_us);
            return Action::Update { record: record(rec.term + 1, now_us + p.switch_us, s), revision, kind: Claim::Handover };
        }
    } else {
        st.better_since_us = None;
    }
    Action::Stand
}

/// Whether a block `[t, t + len)` (µs) lies inside a serve window: a block
/// is steered for its whole period, so one that would outlast the window is
/// not served (the next owner's first block may start at the window's end).
pub fn serves(window: Option<(u64, u64)>, t_us: u64, len_us: u64) -> bool {
    window.is_some_and(|(from, until)| from <= t_us && t_us + len_us <= until)
}

/// The interval this site may serve a vehicle in (µs, `[from, until)`), from
/// the record it last saw and, after it lost ownership, the window it held
/// before (`previous`). `None`: it may not serve.
pub fn serve_window(me: &str, rec: &TrackRecord, previous: Option<(u64, u64)>) -> Option<(u64, u64)> {
    if rec.owner == me {
        return Some((rec.serve_from_us, rec.lease_until_us));
    }
    // Handed over: serve what was ours up to the new owner's start.
    previous.map(|(from, until)| (from, until.min(rec.serve_from_us))).filter(|(f, u)| f < u)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn est() -> SharedEstimate {
        SharedEstimate {
            t_unix_us: 0,
            lat_deg: 47.0,
            lon_deg: 8.0,
            alt_m: 500.0,
            vel_ned_mps: [0.0, 20.0, 0.0],
            pos_sigma_m: 2.0,
            bearing_deg: 90.0,
            elevation_deg: 20.0,
            angle_std_deg: None,
            gain_pred: 0.99,
        }
    }

    fn cand(score: f64) -> Candidate {
        Candidate { score_db: Some(score), estimate: est() }
    }

    #[test]
    fn score_is_gain_over_free_space_loss() {
        assert_eq!(score_db(1000.0, 1.0, true), Some(0.0));
        let s = score_db(2000.0, 0.5, true).unwrap();
        assert!((s - (-3.0103 - 6.0206)).abs() < 1e-3, "{s}");
        assert_eq!(score_db(1000.0, 1.0, false), None);
        assert_eq!(score_db(1000.0, 0.0, true), None);
        assert_eq!(score_db(f64::NAN, 1.0, true), None);
    }

    #[test]
    fn first_site_creates_then_renews_at_the_renew_period() {
        let p = HandoverParams::default();
        let mut st = Candidacy::default();
        let Action::Create(r) = decide("a", 1_000, &cand(5.0), None, &mut st, &p) else { panic!() };
        assert_eq!((r.owner.as_str(), r.term, r.serve_from_us, r.lease_until_us), ("a", 1, 1_000, 1_000 + p.lease_us));
        assert_eq!(decide("a", 50_000, &cand(5.0), Some((&r, 7)), &mut st, &p), Action::Stand, "renew not due");
        let Action::Update { record, revision, kind } = decide("a", 101_000, &cand(5.0), Some((&r, 7)), &mut st, &p) else { panic!() };
        assert_eq!((revision, kind, record.term, record.serve_from_us, record.lease_until_us), (7, Claim::Renew, 1, 1_000, 101_000 + p.lease_us));
    }

    #[test]
    fn handover_needs_the_margin_for_the_hold_time() {
        let p = HandoverParams::default();
        let mut owner = Candidacy::default();
        let Action::Create(r) = decide("a", 0, &cand(0.0), None, &mut owner, &p) else { panic!() };
        let mut b = Candidacy::default();
        // 0.9 dB better: below the margin, never claims.
        for t in (0..2_000_000).step_by(100_000) {
            let mut r = r.clone();
            r.lease_until_us = t + p.lease_us;
            assert_eq!(decide("b", t, &cand(0.9), Some((&r, 1)), &mut b, &p), Action::Stand);
        }
        // 2 dB better: claims once held for 0.5 s, serving from now + switch.
        let mut claimed = None;
        for t in (2_000_000..3_000_000).step_by(100_000) {
            let mut r = r.clone();
            r.lease_until_us = t + p.lease_us;
            if let Action::Update { record, kind, .. } = decide("b", t, &cand(2.0), Some((&r, 1)), &mut b, &p) {
                claimed = Some((t, record, kind));
                break;
            }
        }
        let (t, rec, kind) = claimed.expect("claimed");
        assert_eq!((t, kind, rec.term, rec.serve_from_us), (2_500_000, Claim::Handover, 2, 2_550_000));
        // A dip below the margin restarts the hold.
        let mut c = Candidacy::default();
        let live = |t: u64| {
            let mut r = r.clone();
            r.lease_until_us = t + p.lease_us;
            r
        };
        assert_eq!(decide("c", 0, &cand(2.0), Some((&live(0), 1)), &mut c, &p), Action::Stand);
        assert_eq!(decide("c", 400_000, &cand(0.5), Some((&live(400_000), 1)), &mut c, &p), Action::Stand);
        assert_eq!(decide("c", 600_000, &cand(2.0), Some((&live(600_000), 1)), &mut c, &p), Action::Stand, "hold restarted at 0.6 s");
        assert!(matches!(decide("c", 1_100_000, &cand(2.0), Some((&live(1_100_000), 1)), &mut c, &p), Action::Update { kind: Claim::Handover, .. }));
    }

    #[test]
    fn lapsed_lease_is_taken_over_best_site_first() {
        let p = HandoverParams::default();
        let mut st = Candidacy::default();
        let Action::Create(r) = decide("a", 0, &cand(0.0), None, &mut st, &p) else { panic!() };
        let lapse = r.lease_until_us;
        assert!(takeover_delay_us(15.0, &p) < takeover_delay_us(0.0, &p));
        let first_claim = |score: f64| {
            let mut st = Candidacy::default();
            (lapse..lapse + 1_000_000).step_by(1_000).find(|&t| matches!(decide("b", t, &cand(score), Some((&r, 3)), &mut st, &p), Action::Update { kind: Claim::Takeover, .. }))
        };
        let (good, bad) = (first_claim(15.0).unwrap(), first_claim(-5.0).unwrap());
        assert_eq!(good, lapse + takeover_delay_us(15.0, &p));
        assert!(bad > good, "{bad} {good}");
        // Before the lease ends, a better site still has to hold its margin.
        let mut st = Candidacy::default();
        assert_eq!(decide("b", lapse - 1, &cand(30.0), Some((&r, 3)), &mut st, &p), Action::Stand);
        // A site that cannot serve the vehicle never claims it.
        let none = Candidate { score_db: None, estimate: est() };
        assert_eq!(decide("b", lapse + 5_000_000, &none, Some((&r, 3)), &mut Candidacy::default(), &p), Action::Stand);
    }

    #[test]
    fn serve_windows_of_old_and_new_owner_do_not_overlap() {
        let p = HandoverParams { hold_us: 100_000, ..HandoverParams::default() };
        let mut a = Candidacy::default();
        let Action::Create(ra) = decide("a", 0, &cand(0.0), None, &mut a, &p) else { panic!() };
        let wa = serve_window("a", &ra, None);
        assert_eq!(wa, Some((0, p.lease_us)));
        let mut b = Candidacy { better_since_us: Some(0), ..Default::default() };
        let Action::Update { record: rb, kind: Claim::Handover, .. } = decide("b", 300_000, &cand(9.0), Some((&ra, 1)), &mut b, &p) else { panic!() };
        let wa2 = serve_window("a", &rb, wa).unwrap();
        let wb = serve_window("b", &rb, None).unwrap();
        assert_eq!(wa2.1, wb.0, "a stops where b starts");
        assert!(wa2.0 < wa2.1 && wb.0 < wb.1);
        assert_eq!(serve_window("c", &rb, None), None);
        // Block by block: a's last block ends by b's start, b's first starts there.
        let tp = 10_000;
        let last_a = (0..wa2.1).step_by(7_000).filter(|&t| serves(Some(wa2), t, tp)).max().unwrap();
        let first_b = (wb.0 - 20_000..wb.1).step_by(3_000).find(|&t| serves(Some(wb), t, tp)).unwrap();
        assert!(last_a + tp <= wb.0 && first_b >= wb.0, "{last_a} {first_b} {wb:?}");
    }

    #[test]
    fn cut_off_owner_stops_before_anyone_may_claim() {
        // The owner's window ends at its lease; the earliest claim is a grace later.
        let p = HandoverParams::default();
        let mut a = Candidacy::default();
        let Action::Create(r) = decide("a", 0, &cand(0.0), None, &mut a, &p) else { panic!() };
        let (_, until) = serve_window("a", &r, None).unwrap();
        let earliest = (0..3_000_000u64).step_by(1_000).find(|&t| matches!(decide("b", t, &cand(40.0), Some((&r, 1)), &mut Candidacy::default(), &p), Action::Update { kind: Claim::Takeover, .. })).unwrap();
        assert!(earliest >= until + p.grace_us, "{earliest} {until}");
    }

    #[test]
    fn params_are_validated() {
        assert!(HandoverParams::default().validate().is_ok());
        assert!(HandoverParams { renew_us: 200_000, ..Default::default() }.validate().is_err());
        assert!(HandoverParams { lease_us: 200_000, ..Default::default() }.validate().is_err());
        assert!(HandoverParams { margin_db: -1.0, ..Default::default() }.validate().is_err());
        assert!(HandoverParams { switch_us: 2_000_000, ..Default::default() }.validate().is_err());
    }
}
