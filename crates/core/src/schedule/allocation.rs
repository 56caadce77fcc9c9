//! The frame's arithmetic: which vehicles may not share a symbol (beams within the separation), weighted water-filling of the data symbols under per-group caps, and McNaughton's wrap-around that lays the shares on the chains without a vehicle (or a group) ever on two chains at once.
use crate::array::Upa;

/// Angular separation of two directions in beamwidths: per resolved axis
/// of n elements the u (or v) difference over the main lobe's half width
/// 2/n, combined as a Euclidean norm; an axis of one element separates
/// nothing.
pub fn separation(upa: &Upa, a: [f64; 2], b: [f64; 2]) -> f64 {
    let r = upa.resolves();
    let du = if r[0] { (a[0] - b[0]) * upa.nx as f64 / 2.0 } else { 0.0 };
    let dv = if r[1] { (a[1] - b[1]) * upa.ny as f64 / 2.0 } else { 0.0 };
    du.hypot(dv)
}

/// Groups of vehicles that may not be served at the same time: the
/// connected components of "closer than `min_sep` beamwidths" (a chain
/// A–B–C groups all three, though A and C might pair: conservative, and a
/// group's members simply take turns). Groups in order of their first
/// member; members in input order.
pub fn conflict_groups(upa: &Upa, uv: &[[f64; 2]], min_sep: f64) -> Vec<Vec<usize>> {
    let n = uv.len();
    let mut parent: Vec<usize> = (0..n).collect();
    fn root(p: &mut [usize], mut i: usize) -> usize {
        while p[i] != i {
            p[i] = p[p[i]];
            i = p[i];
        }
        i
    }
    for i in 0..n {
        for j in i + 1..n {
            if separation(upa, uv[i], uv[j]) < min_sep {
                let (a, b) = (root(&mut parent, i), root(&mut parent, j));
                parent[a.max(b)] = a.min(b);
            }
        }
    }
    let mut groups: Vec<Vec<usize>> = Vec::new();
    let mut of_root: Vec<Option<usize>> = vec![None; n];
    for i in 0..n {
        let r = root(&mut parent, i);
        match of_root[r] {
            Some(g) => groups[g].push(i),
            None => {
                of_root[r] = Some(groups.len());
                groups.push(vec![i]);
            }
        }
    }
    groups
}

/// Share `total` among items of `weight` (> 0) each capped at `cap`:
/// proportional to weight, an item that would pass its cap held at it and
/// the rest shared again (at most one pass per item). Σ ≤ total, each ≤ cap.
pub fn water_fill(total: f64, weight: &[f64], cap: &[f64]) -> Vec<f64> {
    let n = weight.len();
    let mut out = vec![0.0; n];
    let mut open: Vec<usize> = (0..n).filter(|&i| cap[i] > 0.0 && weight[i] > 0.0).collect();
    let mut left = total.max(0.0);
    while !open.is_empty() && left > 1e-12 {
        let w: f64 = open.iter().map(|&i| weight[i]).sum();
        let level = left / w;
        let full: Vec<usize> = open.iter().copied().filter(|&i| weight[i] * level >= cap[i] - out[i]).collect();
        if full.is_empty() {
            for &i in &open {
                out[i] += weight[i] * level;
            }
            break;
        }
        for &i in &full {
            left -= cap[i] - out[i];
            out[i] = cap[i];
        }
        open.retain(|i| !full.contains(i));
    }
    out
}

/// Whole symbols from real shares: each floored, the symbols left (up to
/// ⌊Σ⌋ in all) to the largest remainders whose item is below its cap.
pub fn whole_symbols(shares: &[f64], cap: &[usize]) -> Vec<usize> {
    let mut out: Vec<usize> = shares.iter().zip(cap).map(|(&s, &c)| (s.max(0.0).floor() as usize).min(c)).collect();
    let target = (shares.iter().sum::<f64>() + 1e-9).floor() as usize;
    let mut rest: Vec<(f64, usize)> = shares.iter().enumerate().map(|(i, &s)| (s - s.floor(), i)).collect();
    rest.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    let mut have: usize = out.iter().sum();
    for (_, i) in rest {
        if have >= target {
            break;
        }
        if out[i] < cap[i] {
            out[i] += 1;
            have += 1;
        }
    }
    out
}

/// One contiguous stretch of one chain given to one job: [start, end) in symbols.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Placed {
    pub job: usize,
    pub chain: usize,
    pub start: usize,
    pub end: usize,
}

/// McNaughton's wrap-around: jobs of `len` symbols laid one after another
/// on chain 0 from `from`, wrapping to the next chain at `to`. A job no
/// longer than `to − from` never overlaps itself in time (its wrapped part
/// ends before its first part starts), so consecutive jobs of one group
/// whose sum is within `to − from` never overlap each other either. Jobs
/// that do not fit on the chains are cut (their placed length is less).
pub fn wrap(len: &[usize], chains: usize, from: usize, to: usize) -> Vec<Placed> {
    let mut out = Vec::new();
    let (mut chain, mut t) = (0, from);
    for (job, &l) in len.iter().enumerate() {
        let mut left = l;
        while left > 0 && chain < chains && to > from {
            let end = (t + left).min(to);
            out.push(Placed { job, chain, start: t, end });
            left -= end - t;
            t = end;
            if t == to {
                chain += 1;
                t = from;
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn water_fill_holds_caps_and_shares_the_rest_by_weight() {
        let s = water_fill(100.0, &[1.0, 1.0, 2.0], &[10.0, 100.0, 100.0]);
        assert!((s[0] - 10.0).abs() < 1e-9 && (s[1] - 30.0).abs() < 1e-9 && (s[2] - 60.0).abs() < 1e-9, "{s:?}");
        let s = water_fill(100.0, &[1.0, 1.0], &[10.0, 20.0]);
        assert_eq!(s, vec![10.0, 20.0]);
        assert_eq!(whole_symbols(&[1.5, 1.5, 1.0], &[9, 9, 9]).iter().sum::<usize>(), 4);
    }

    #[test]
    fn groups_join_vehicles_within_the_separation_transitively() {
        let upa = Upa::new(8, 8);
        // 0.2 apart in u is 0.8 beamwidths on 8 elements.
        let g = conflict_groups(&upa, &[[0.0, 0.0], [0.2, 0.0], [0.4, 0.0], [-0.6, 0.0]], 1.0);
        assert_eq!(g, vec![vec![0, 1, 2], vec![3]]);
        assert!((separation(&upa, [0.0, 0.0], [0.5, 0.0]) - 2.0).abs() < 1e-12);
        // A 16×1 array separates nothing in v.
        assert_eq!(separation(&Upa::new(16, 1), [0.0, 0.0], [0.0, 0.9]), 0.0);
    }

    #[test]
    fn wrap_never_puts_a_job_on_two_chains_at_once() {
        let p = wrap(&[70, 70, 60], 2, 10, 110);
        let total: usize = p.iter().map(|r| r.end - r.start).sum();
        assert_eq!(total, 200);
        for a in &p {
            for b in &p {
                if a != b && a.job == b.job {
                    assert!(a.end <= b.start || b.end <= a.start, "{a:?} {b:?}");
                }
            }
        }
    }
}
