//! The bounded process-wide cache of critical gains, keyed by the bits of the constants the
//! search reads and the sign.

use std::collections::HashMap;
use std::sync::{Mutex, OnceLock, PoisonError};

use crate::ModeConstants;
use crate::sign::FeedbackSign;

/// Entries of the critical-gain cache before it is emptied.
pub(super) const CACHE_CAPACITY: usize = 1024;

/// Cache key: the bits of the constants [`super::critical_gain_uncached`] reads, and the sign.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub(super) struct CacheKey {
    bits: [u64; 6],
    sign: FeedbackSign,
}

impl CacheKey {
    pub(super) fn new(c: &ModeConstants, sign: FeedbackSign) -> Self {
        Self {
            bits: [c.length, c.tau, c.v_star, c.h, c.l, c.c].map(f64::to_bits),
            sign,
        }
    }
}

type GainCache = Mutex<HashMap<CacheKey, Option<f64>>>;

pub(super) fn cache() -> &'static GainCache {
    static CACHE: OnceLock<GainCache> = OnceLock::new();
    CACHE.get_or_init(|| Mutex::new(HashMap::new()))
}

pub(super) fn cache_get(key: &CacheKey) -> Option<Option<f64>> {
    // A poisoned lock only means another thread panicked mid-insert; the map is still valid.
    let map = cache().lock().unwrap_or_else(PoisonError::into_inner);
    map.get(key).copied()
}

pub(super) fn cache_put(key: CacheKey, k: Option<f64>) {
    let mut map = cache().lock().unwrap_or_else(PoisonError::into_inner);
    if map.len() >= CACHE_CAPACITY {
        map.clear();
    }
    map.insert(key, k);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::samples::{paper_modes, paper_segment};
    use crate::stability::{critical_gain, critical_gain_uncached};

    #[test]
    fn cache_is_bounded_and_serves_what_it_stored() {
        let c0 = paper_modes()[0].constants(&paper_segment(), 0.0).unwrap();
        let k = critical_gain(&c0, FeedbackSign::Negative).unwrap();
        assert_eq!(
            k,
            critical_gain_uncached(&c0, FeedbackSign::Negative).unwrap()
        );
        assert_eq!(
            cache_get(&CacheKey::new(&c0, FeedbackSign::Negative)),
            Some(k)
        );
        // The sign is part of the key.
        assert_eq!(cache_get(&CacheKey::new(&c0, FeedbackSign::Paper)), None);
        for i in 0..2 * CACHE_CAPACITY + 7 {
            let mut c = c0;
            c.length = 1000.0 + i as f64;
            cache_put(CacheKey::new(&c, FeedbackSign::Paper), Some(i as f64));
            let len = cache().lock().unwrap().len();
            assert!((1..=CACHE_CAPACITY).contains(&len), "{len} entries");
        }
        // A hit is served from the cache: a planted value comes back instead of the search's.
        let mut c = c0;
        c.length = 1234.5;
        cache_put(CacheKey::new(&c, FeedbackSign::Negative), Some(42.0));
        assert_eq!(
            critical_gain(&c, FeedbackSign::Negative).unwrap(),
            Some(42.0)
        );
        // Another bit pattern of a field is another key.
        c.length = f64::from_bits(c.length.to_bits() + 1);
        assert_ne!(
            critical_gain(&c, FeedbackSign::Negative).unwrap(),
            Some(42.0)
        );
    }
}
