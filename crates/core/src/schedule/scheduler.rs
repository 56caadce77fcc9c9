//! The frame scheduler (pure, state in and out): admission, each vehicle's pilot allowance, the data shares by policy, and the frame's timeline of pilot and data runs on the RF chains.
use super::allocation::{conflict_groups, water_fill, whole_symbols, wrap};
use super::params::{FrameParams, Policy};
use crate::array::Upa;
use std::collections::BTreeMap;

/// What a served vehicle did in the frame and what the policy weighs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Served<K> {
    pub key: K,
    /// Pilots its scheme measured (within its allowance).
    pub pilots: usize,
    /// The SE its data beam is expected to give (the tracker's `se_pred`:
    /// what a ground station knows; the scoring uses the truth).
    pub se: f64,
    /// Where its data beam points (u, v), for the separation rule.
    pub uv: [f64; 2],
}

/// Pilots or data.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum RunKind {
    Pilot,
    Data,
}

/// A stretch [start, end) of symbols on one chain given to one vehicle
/// (`vehicle`: its index in [`FrameSchedule::allocations`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct Run {
    pub vehicle: usize,
    pub kind: RunKind,
    pub chain: usize,
    pub start: usize,
    pub end: usize,
}

/// One vehicle's part of the frame.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Allocation<K> {
    pub key: K,
    pub pilot_symbols: usize,
    pub data_symbols: usize,
    /// Data symbols over the frame's symbols (1: a chain to itself).
    pub share: f64,
    /// share × expected SE (bit/s/Hz), before any inter-beam interference
    /// ([`super::sinr::throughputs`] scores the overlap).
    pub throughput: f64,
    /// Vehicles in its no-pairing group (1: alone).
    pub group: usize,
}

/// Chain-symbols of the frame by use.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct AirSplit {
    pub pilots: usize,
    pub data: usize,
    pub idle: usize,
}

impl AirSplit {
    /// Fractions [pilots, data, idle] of the frame's chain-symbols.
    pub fn fractions(&self) -> [f64; 3] {
        let t = (self.pilots + self.data + self.idle).max(1) as f64;
        [self.pilots as f64 / t, self.data as f64 / t, self.idle as f64 / t]
    }
}

/// The frame as scheduled.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FrameSchedule<K> {
    pub frame: u64,
    pub symbols: usize,
    pub chains: usize,
    pub allocations: Vec<Allocation<K>>,
    pub runs: Vec<Run>,
    pub split: AirSplit,
    /// Vehicles refused by admission this frame (offered again next frame).
    pub refused: Vec<K>,
}

/// A frame in progress: who is admitted and how many pilots each may still
/// take. Allowances do not depend on the order the vehicles run in.
#[derive(Debug, Clone)]
pub struct FramePlan<K> {
    pub frame: u64,
    pub admitted: Vec<K>,
    pub refused: Vec<K>,
    /// Chain-symbols the pilots may take in all.
    pub pilot_budget: usize,
    /// Each admitted vehicle's guaranteed part of the budget.
    fair: usize,
    spent: usize,
    done: Vec<K>,
}

impl<K: Copy + Ord> FramePlan<K> {
    /// Pilots `key` may measure: its fair part plus what vehicles served
    /// before it left of theirs (0 for a vehicle not admitted).
    pub fn allowance(&self, key: K) -> usize {
        if !self.admitted.contains(&key) || self.done.contains(&key) {
            return 0;
        }
        let waiting = self.admitted.len() - self.done.len() - 1;
        self.pilot_budget.saturating_sub(self.spent).saturating_sub(self.fair * waiting)
    }

    /// `key` measured `pilots` (held to its allowance).
    pub fn spend(&mut self, key: K, pilots: usize) {
        let a = self.allowance(key);
        if self.admitted.contains(&key) && !self.done.contains(&key) {
            self.spent += pilots.min(a);
            self.done.push(key);
        }
    }
}

/// The scheduler's state between frames.
#[derive(Debug, Clone)]
pub struct FrameScheduler<K> {
    pub params: FrameParams,
    upa: Upa,
    pub symbols: usize,
    /// Vehicles in the order they were first offered: admission keeps the
    /// oldest, so a newcomer beyond capacity is refused, not an incumbent.
    order: Vec<K>,
    /// Proportional-fair's average throughput per vehicle.
    average: BTreeMap<K, f64>,
    frame: u64,
    /// Vehicle-frames refused by admission since the start.
    pub refusals: u64,
}

impl<K: Copy + Ord> FrameScheduler<K> {
    pub fn new(params: FrameParams, upa: Upa, symbols: usize) -> Self {
        FrameScheduler { params, upa, symbols, order: Vec::new(), average: BTreeMap::new(), frame: 0, refusals: 0 }
    }

    /// A vehicle gone for good (its place in the admission order freed).
    pub fn forget(&mut self, key: K) {
        self.order.retain(|k| *k != key);
        self.average.remove(&key);
    }

    /// Data symbols each admitted vehicle is guaranteed, and the symbols
    /// the data phase needs for it with `n` vehicles (spread in angle:
    /// ⌈n/R⌉ per chain).
    fn data_floor(&self, n: usize) -> (usize, usize) {
        let per = (self.params.min_share * self.symbols as f64).ceil() as usize;
        (per, per * n.div_ceil(self.params.rf_chains).max(1))
    }

    /// Start a frame for the vehicles `present` (those with a block due).
    pub fn begin(&mut self, present: &[K]) -> FramePlan<K> {
        for k in present {
            if !self.order.contains(k) {
                self.order.push(*k);
            }
        }
        let max = self.params.max_vehicles();
        let (mut admitted, mut refused) = (Vec::new(), Vec::new());
        for k in self.order.iter().filter(|k| present.contains(k)) {
            if admitted.len() < max { admitted.push(*k) } else { refused.push(*k) }
        }
        self.refusals += refused.len() as u64;
        let (_, floor) = self.data_floor(admitted.len());
        let r = self.params.rf_chains;
        let pilot_budget = r * self.symbols.saturating_sub(floor);
        let fair = pilot_budget / admitted.len().max(1);
        self.frame += 1;
        FramePlan { frame: self.frame, admitted, refused, pilot_budget, fair, spent: 0, done: Vec::new() }
    }

    /// Policy weights of the served vehicles.
    fn weights(&self, served: &[Served<K>]) -> Vec<f64> {
        served
            .iter()
            .map(|s| match self.params.policy {
                Policy::RoundRobin => 1.0,
                Policy::ProportionalFair => {
                    let se = s.se.max(1e-6);
                    se / self.average.get(&s.key).copied().unwrap_or(se).max(1e-6)
                }
            })
            .collect()
    }

    /// Data symbols per served vehicle: the floor first, then the rest by
    /// weight, each group within the data phase's `data_len` symbols and
    /// all within R·data_len.
    fn shares(&self, served: &[Served<K>], groups: &[Vec<usize>], data_len: usize) -> Vec<usize> {
        let n = served.len();
        let r = self.params.rf_chains;
        let w = self.weights(served);
        let (per, _) = self.data_floor(n);
        let total = (r * data_len) as f64;
        // The floor: min_share each, shrunk to what the group and chains hold.
        let mut base = vec![0.0; n];
        for g in groups {
            let b = (per as f64).min(data_len as f64 / g.len() as f64).min(total / n as f64);
            for &i in g {
                base[i] = b;
            }
        }
        let gw: Vec<f64> = groups.iter().map(|g| g.iter().map(|&i| w[i]).sum()).collect();
        let gcap: Vec<f64> = groups.iter().map(|g| data_len as f64 - g.iter().map(|&i| base[i]).sum::<f64>()).collect();
        let extra = water_fill(total - base.iter().sum::<f64>(), &gw, &gcap);
        let gshare: Vec<f64> = groups.iter().zip(&extra).map(|(g, e)| g.iter().map(|&i| base[i]).sum::<f64>() + e).collect();
        let gsym = whole_symbols(&gshare, &vec![data_len; groups.len()]);
        let mut out = vec![0; n];
        for ((g, &sym), (&e, &wsum)) in groups.iter().zip(&gsym).zip(extra.iter().zip(&gw)) {
            let member: Vec<f64> = g.iter().map(|&i| base[i] + e * w[i] / wsum.max(1e-12)).collect();
            let scale = if member.iter().sum::<f64>() > 0.0 { sym as f64 / member.iter().sum::<f64>() } else { 0.0 };
            let whole = whole_symbols(&member.iter().map(|m| m * scale).collect::<Vec<_>>(), &vec![sym; g.len()]);
            for (&i, d) in g.iter().zip(whole) {
                out[i] = d;
            }
        }
        out
    }

    /// End the frame: pilots packed at its start on the R chains, the data
    /// symbols shared among `served` (the admitted vehicles that ran a
    /// block, in the order given), the timeline and the split.
    pub fn finish(&mut self, plan: FramePlan<K>, served: &[Served<K>]) -> FrameSchedule<K> {
        let (r, n) = (self.params.rf_chains, self.symbols);
        let served: Vec<Served<K>> = served.iter().copied().filter(|s| plan.admitted.contains(&s.key)).collect();
        let pilots: Vec<usize> = served.iter().map(|s| s.pilots).collect();
        let pilot_len = pilots.iter().sum::<usize>().div_ceil(r).min(n);
        let data_len = n - pilot_len;
        let groups = if r > 1 {
            conflict_groups(&self.upa, &served.iter().map(|s| s.uv).collect::<Vec<_>>(), self.params.min_separation)
        } else {
            (0..served.len()).map(|i| vec![i]).collect()
        };
        let data = self.shares(&served, &groups, data_len);
        let mut runs: Vec<Run> = wrap(&pilots, r, 0, pilot_len)
            .into_iter()
            .map(|p| Run { vehicle: p.job, kind: super::RunKind::Pilot, chain: p.chain, start: p.start, end: p.end })
            .collect();
        // Data jobs group by group, members consecutive (McNaughton keeps a
        // group off two chains at once).
        let job_order: Vec<usize> = groups.iter().flatten().copied().collect();
        let lens: Vec<usize> = job_order.iter().map(|&i| data[i]).collect();
        runs.extend(wrap(&lens, r, pilot_len, n).into_iter().map(|p| Run { vehicle: job_order[p.job], kind: super::RunKind::Data, chain: p.chain, start: p.start, end: p.end }));
        let mut group_of = vec![1; served.len()];
        for g in &groups {
            for &i in g {
                group_of[i] = g.len();
            }
        }
        let allocations: Vec<Allocation<K>> = served
            .iter()
            .enumerate()
            .map(|(i, s)| {
                let share = data[i] as f64 / n.max(1) as f64;
                Allocation { key: s.key, pilot_symbols: s.pilots, data_symbols: data[i], share, throughput: share * s.se, group: group_of[i] }
            })
            .collect();
        let tc = self.params.pf_time_constant_frames;
        for a in &allocations {
            let avg = self.average.entry(a.key).or_insert(a.throughput);
            *avg += (a.throughput - *avg) / tc;
        }
        let (p, d) = (pilots.iter().sum::<usize>().min(r * n), data.iter().sum::<usize>());
        let split = AirSplit { pilots: p, data: d, idle: (r * n).saturating_sub(p + d) };
        FrameSchedule { frame: plan.frame, symbols: n, chains: r, allocations, runs, split, refused: plan.refused }
    }
}
