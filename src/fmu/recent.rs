//! A small per-process cache of the most recently used results of a deterministic
//! computation, keyed by bytes: the designs of parameter sets ([`super::designs`]) and
//! the fresh instances of configuration texts (`ControllerFmu::instantiate`).

use std::sync::Mutex;

/// The `capacity` most recently used `(key, value)` pairs, the most recent first.
pub struct Recent<V> {
    entries: Mutex<Vec<(Vec<u8>, V)>>,
    capacity: usize,
}

impl<V: Clone> Recent<V> {
    /// An empty cache of at most `capacity` entries.
    pub const fn new(capacity: usize) -> Recent<V> {
        Recent {
            entries: Mutex::new(Vec::new()),
            capacity,
        }
    }

    /// The value of `key`: from the cache, or computed by `compute` (without the lock
    /// held, so a slow computation does not block other instances) and kept.
    pub fn get_or_compute(&self, key: Vec<u8>, compute: impl FnOnce() -> V) -> V {
        // a poisoned lock (a panic while it was held: never inside `compute`, which runs
        // unlocked) only means a lost entry: the cache is rebuilt
        let lock = || self.entries.lock().unwrap_or_else(|p| p.into_inner());
        {
            let mut entries = lock();
            if let Some(i) = entries.iter().position(|(k, _)| *k == key) {
                let e = entries.remove(i);
                let v = e.1.clone();
                entries.insert(0, e);
                return v;
            }
        }
        let v = compute();
        let mut entries = lock();
        entries.insert(0, (key, v.clone()));
        entries.truncate(self.capacity);
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_the_most_recent_and_computes_only_misses() {
        let cache: Recent<u32> = Recent::new(2);
        let mut computed = 0;
        let mut get = |k: u8, v: u32| {
            cache.get_or_compute(vec![k], || {
                computed += 1;
                v
            })
        };
        assert_eq!(get(1, 10), 10);
        assert_eq!(get(2, 20), 20);
        assert_eq!(get(1, 99), 10); // hit: 1 is now the most recent
        assert_eq!(get(3, 30), 30); // evicts 2
        assert_eq!(get(1, 99), 10);
        assert_eq!(get(2, 21), 21); // recomputed
        assert_eq!(computed, 4);
    }
}
