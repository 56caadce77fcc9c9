//! The ownership task: keeps the JetStream key-value bucket of track records in view (a watch), and every tick applies the core's handover rule to each vehicle this site tracks — create, renew, hand over or take over, always by compare-and-swap on the key's revision — and sets the site's serve windows from what it holds.
use super::shared::{Shared, State};
use super::subjects;
use crate::clock::unix_time_us;
use async_nats::jetstream::kv::{self, Store};
use futures_util::StreamExt;
use std::collections::HashMap;
use std::time::Duration;
use tokio::sync::watch;
use uavbeam_core::handover::{self, Action, Candidacy, Claim, HandoverParams, TrackRecord};
use uavbeam_core::vehicle::VehicleKey;

/// A candidate older than this is a vehicle the site no longer tracks.
const CANDIDATE_FRESH_US: u64 = 500_000;

/// Open the bucket, creating it if no site has. The bucket is made as the
/// stream JetStream's key-value layer expects (`KV_<bucket>` on
/// `$KV.<bucket>.>`, one message per key, rollups, no deletes, direct gets)
/// with `create_stream`: the client's own `create_key_value` first reads
/// the account's limits, whose reply from a 2.9 server it cannot parse.
pub async fn bucket(js: &async_nats::jetstream::Context, name: &str) -> anyhow::Result<Store> {
    use async_nats::jetstream::stream;
    if let Ok(s) = js.get_key_value(name).await {
        return Ok(s);
    }
    let cfg = stream::Config {
        name: format!("KV_{name}"),
        description: Some("uavbeam track records (docs/bus.md)".into()),
        subjects: vec![format!("$KV.{name}.>")],
        // Only the latest record matters; revisions still grow for compare-and-swap.
        max_messages_per_subject: 1,
        discard: stream::DiscardPolicy::New,
        allow_rollup: true,
        deny_delete: true,
        allow_direct: true,
        max_age: Duration::ZERO,
        max_bytes: -1,
        max_messages: -1,
        max_message_size: -1,
        num_replicas: 1,
        duplicate_window: Duration::from_secs(120),
        storage: stream::StorageType::File,
        ..Default::default()
    };
    if let Err(e) = js.create_stream(cfg).await {
        // Another site may have created it meanwhile: opening it decides.
        tracing::debug!(error = %e, bucket = name, "bus: creating the track bucket failed");
    }
    js.get_key_value(name).await.map_err(|e| anyhow::anyhow!("bucket {name}: {e}"))
}

/// The outcome of one write.
#[derive(Debug)]
pub enum Written {
    Ok(u64),
    /// The record changed (or exists) since we read it: a race lost.
    Conflict,
    Failed(String),
}

/// Write `action`'s record by compare-and-swap: create only if absent,
/// update only at the revision it was decided on.
pub async fn write(store: &Store, key: &str, action: &Action) -> Written {
    let (rec, revision) = match action {
        Action::Create(r) => (r, None),
        Action::Update { record, revision, .. } => (record, Some(*revision)),
        Action::Stand => return Written::Conflict,
    };
    let bytes = match serde_json::to_vec(rec) {
        Ok(b) => bytes::Bytes::from(b),
        Err(e) => return Written::Failed(e.to_string()),
    };
    match revision {
        None => match store.create(key, bytes).await {
            Ok(r) => Written::Ok(r),
            Err(e) if e.kind() == kv::CreateErrorKind::AlreadyExists => Written::Conflict,
            Err(e) => Written::Failed(e.to_string()),
        },
        Some(rev) => match store.update(key, bytes, rev).await {
            Ok(r) => Written::Ok(r),
            Err(e) if e.kind() == kv::UpdateErrorKind::WrongLastRevision => Written::Conflict,
            Err(e) => Written::Failed(e.to_string()),
        },
    }
}

/// A record seen on the watch (or written by us): remember it, and if it
/// took a vehicle from us, shorten our window to its start.
pub fn on_record(me: &str, st: &mut State, key: VehicleKey, rec: TrackRecord, revision: u64) {
    if st.records.get(&key).is_some_and(|(_, r)| *r >= revision) {
        return; // older than what we have (our own write, seen late)
    }
    let previous = st.windows.get(&key).copied();
    let was_ours = st.records.get(&key).is_some_and(|(r, _)| r.owner == me);
    match handover::serve_window(me, &rec, previous) {
        Some(w) => st.windows.insert(key, w),
        None => st.windows.remove(&key),
    };
    if was_ours && rec.owner != me {
        st.counters.handovers_out += 1;
        tracing::info!(vehicle = %key, to = %rec.owner, term = rec.term, serve_until_us = rec.serve_from_us, "handover: another site takes the vehicle");
    }
    st.records.insert(key, (rec, revision));
}

async fn stopped(stop: &mut watch::Receiver<bool>) {
    let _ = stop.wait_for(|s| *s).await;
}

/// Run until `stop`: the watch and the ticks. Errors are logged and retried
/// (the bus may restart); they never stop the ground station.
pub async fn run(client: async_nats::Client, bucket_name: String, me: String, params: HandoverParams, shared: Shared, mut stop: watch::Receiver<bool>) {
    let js = async_nats::jetstream::new(client.clone());
    let mut candidacy: HashMap<VehicleKey, Candidacy> = HashMap::new();
    let tick_every = Duration::from_micros((params.renew_us / 2).max(5_000));
    let mut backoff = Duration::from_millis(100);
    'connect: loop {
        let store = tokio::select! {
            _ = stopped(&mut stop) => return,
            s = bucket(&js, &bucket_name) => s,
        };
        let store = match store {
            Ok(s) => s,
            Err(e) => {
                tracing::warn!(error = %e, "bus: track bucket unavailable, retrying");
                tokio::time::sleep(backoff).await;
                backoff = (backoff * 2).min(Duration::from_secs(2));
                continue;
            }
        };
        let mut watch = match store.watch_all().await {
            Ok(w) => w,
            Err(e) => {
                tracing::warn!(error = %e, "bus: cannot watch the track bucket, retrying");
                tokio::time::sleep(backoff).await;
                continue;
            }
        };
        backoff = Duration::from_millis(100);
        shared.lock().connected = true;
        tracing::info!(bucket = %bucket_name, site = %me, "bus: track bucket open");
        let mut ticker = tokio::time::interval(tick_every);
        ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
        loop {
            tokio::select! {
                _ = stopped(&mut stop) => return,
                entry = watch.next() => match entry {
                    Some(Ok(e)) => {
                        let Some(key) = subjects::parse_track_key(&e.key) else { continue };
                        if e.operation != kv::Operation::Put {
                            shared.lock().records.remove(&key);
                            continue;
                        }
                        match serde_json::from_slice::<TrackRecord>(&e.value) {
                            Ok(rec) => on_record(&me, &mut shared.lock(), key, rec, e.revision),
                            Err(err) => tracing::debug!(key = %e.key, error = %err, "bus: unreadable track record ignored"),
                        }
                    }
                    Some(Err(e)) => {
                        tracing::warn!(error = %e, "bus: track watch failed, reopening");
                        shared.lock().connected = false;
                        continue 'connect;
                    }
                    None => {
                        shared.lock().connected = false;
                        continue 'connect;
                    }
                },
                _ = ticker.tick() => tick(&store, &me, &params, &shared, &mut candidacy).await,
            }
        }
    }
}

/// One pass of the rule over the vehicles this site tracks; the writes go
/// out together.
async fn tick(store: &Store, me: &str, params: &HandoverParams, shared: &Shared, candidacy: &mut HashMap<VehicleKey, Candidacy>) {
    let now = unix_time_us();
    let actions: Vec<(VehicleKey, Action)> = {
        let mut st = shared.lock();
        st.candidates.retain(|_, f| now.saturating_sub(f.at_us) < CANDIDATE_FRESH_US);
        let cands: Vec<_> = st.candidates.iter().map(|(k, f)| (*k, f.candidate)).collect();
        candidacy.retain(|k, _| st.candidates.contains_key(k));
        cands
            .into_iter()
            .filter_map(|(key, cand)| {
                let current = st.records.get(&key).map(|(r, rev)| (r, *rev));
                let c = candidacy.entry(key).or_default();
                tracing::trace!(vehicle = %key, score_db = ?cand.score_db, owner = current.map(|(r, _)| r.owner.as_str()), "bus: deciding");
                match handover::decide(me, now, &cand, current, c, params) {
                    Action::Stand => None,
                    a => Some((key, a)),
                }
            })
            .collect()
    };
    if actions.is_empty() {
        return;
    }
    let writes = actions.iter().map(|(key, a)| {
        let k = subjects::track_key(*key);
        async move { write(store, &k, a).await }
    });
    let results = futures_util::future::join_all(writes).await;
    let mut st = shared.lock();
    for ((key, action), result) in actions.into_iter().zip(results) {
        match result {
            Written::Ok(revision) => {
                let (rec, kind) = match action {
                    Action::Create(r) => (r, None),
                    Action::Update { record, kind, .. } => (record, Some(kind)),
                    Action::Stand => continue,
                };
                match kind {
                    None => {
                        st.counters.created += 1;
                        tracing::info!(vehicle = %key, term = rec.term, score_db = rec.score_db, "bus: vehicle claimed (first record)");
                    }
                    Some(Claim::Renew) => st.counters.renewals += 1,
                    Some(Claim::Handover) => {
                        st.counters.handovers_in += 1;
                        let from = st.records.get(&key).map(|(r, _)| r.owner.clone()).unwrap_or_default();
                        tracing::info!(vehicle = %key, from = %from, term = rec.term, score_db = rec.score_db, "handover: this site takes the vehicle");
                    }
                    Some(Claim::Takeover) => {
                        st.counters.takeovers += 1;
                        let from = st.records.get(&key).map(|(r, _)| r.owner.clone()).unwrap_or_default();
                        tracing::warn!(vehicle = %key, from = %from, term = rec.term, "takeover: the owner's lease lapsed, this site serves the vehicle");
                    }
                }
                on_record(me, &mut st, key, rec, revision);
            }
            Written::Conflict => {
                st.counters.cas_conflicts += 1;
                tracing::debug!(vehicle = %key, "bus: record changed under us (another site wrote first)");
            }
            Written::Failed(e) => {
                st.counters.write_errors += 1;
                tracing::debug!(vehicle = %key, error = %e, "bus: track write failed");
            }
        }
    }
}
