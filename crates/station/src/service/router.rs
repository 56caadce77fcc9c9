//! Which tracker worker owns which vehicle.
use uavbeam_core::vehicle::VehicleKey;
use std::collections::HashMap;

/// Which tracker worker owns each vehicle: a new vehicle goes to the worker
/// with the fewest, and stays there until it is evicted (its tracker state
/// lives on that worker).
#[derive(Debug)]
pub struct Router {
    owner: HashMap<VehicleKey, usize>,
    load: Vec<usize>,
}

impl Router {
    pub fn new(workers: usize) -> Self {
        Router { owner: HashMap::new(), load: vec![0; workers.max(1)] }
    }

    /// The worker of `key`, assigning the least-loaded one (lowest index on
    /// a tie) on first sight.
    pub fn route(&mut self, key: VehicleKey) -> usize {
        if let Some(&w) = self.owner.get(&key) {
            return w;
        }
        let w = (0..self.load.len()).min_by_key(|&i| (self.load[i], i)).unwrap_or(0);
        self.load[w] += 1;
        self.owner.insert(key, w);
        w
    }

    /// Forget `key`; returns the worker that owned it.
    pub fn release(&mut self, key: VehicleKey) -> Option<usize> {
        let w = self.owner.remove(&key)?;
        self.load[w] = self.load[w].saturating_sub(1);
        Some(w)
    }

    /// Vehicles per worker.
    pub fn load(&self) -> &[usize] {
        &self.load
    }
}

#[cfg(test)]
mod tests {
    use super::Router;
    use uavbeam_core::vehicle::VehicleKey;

    fn key(sysid: u8) -> VehicleKey {
        VehicleKey { sysid, compid: 1 }
    }

    #[test]
    fn vehicles_with_the_same_compid_spread_over_the_workers_and_stay_put() {
        // (An earlier hash, (256·sysid + compid) mod 2, put every compid-1
        // vehicle on worker 1.)
        let mut r = Router::new(2);
        let first: Vec<usize> = (1..=8).map(|s| r.route(key(s))).collect();
        assert_eq!(r.load(), &[4, 4]);
        let again: Vec<usize> = (1..=8).map(|s| r.route(key(s))).collect();
        assert_eq!(first, again, "a vehicle's worker never changes while it is tracked");
        // Two vehicles of worker 0 leave: the next two newcomers go there.
        let on0: Vec<u8> = (1..=8).filter(|&s| first[s as usize - 1] == 0).take(2).collect();
        for s in &on0 {
            assert_eq!(r.release(key(*s)), Some(0));
        }
        assert_eq!(r.release(key(200)), None);
        assert_eq!((r.route(key(9)), r.route(key(10))), (0, 0));
        assert_eq!(r.load(), &[4, 4]);
    }
}
