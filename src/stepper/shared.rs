//! A cache of immutable tables shared between live instances (`SharedCache`): the element
//! kernels (`kernel.rs`) and the kink tables (`kink_tables.rs`) are built once per key and
//! freed with the last instance that uses them.

use std::sync::{Arc, Mutex, MutexGuard, Weak};

/// Weak references to the tables of live instances, by key. Tables leave the cache with the
/// last instance that holds them ([`SharedCache::release`]): a weak reference alone would keep
/// the allocation alive.
pub(super) struct SharedCache<K, V> {
    entries: Mutex<Vec<(K, Weak<V>)>>,
}

impl<K: PartialEq + Copy, V> SharedCache<K, V> {
    pub(super) const fn new() -> Self {
        SharedCache { entries: Mutex::new(Vec::new()) }
    }

    fn lock(&self) -> MutexGuard<'_, Vec<(K, Weak<V>)>> {
        // a poisoned lock only means another thread panicked while holding it; the list of
        // weak references stays consistent
        self.entries.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The tables of `key`: a live instance's, or built by `build` (outside the lock, since
    /// a build may create instances itself) and cached; `None` when `build` gives none.
    pub(super) fn get_or_build(&self, key: K, build: impl FnOnce() -> Option<V>) -> Option<Arc<V>> {
        {
            let mut c = self.lock();
            c.retain(|(_, w)| w.strong_count() > 0);
            if let Some(v) = c.iter().find(|(k, _)| *k == key).and_then(|(_, w)| w.upgrade()) {
                return Some(v);
            }
        }
        let v = Arc::new(build()?);
        self.lock().push((key, Arc::downgrade(&v)));
        Some(v)
    }

    /// Drops the entry of `v` when the caller's `own` references are the last ones (called as
    /// an instance goes), and the entries of tables no instance holds any more.
    pub(super) fn release(&self, v: &Arc<V>, own: usize) {
        let mut c = self.lock();
        let last = Arc::strong_count(v) == own;
        c.retain(|(_, w)| !(last && std::ptr::eq(w.as_ptr(), Arc::as_ptr(v))) && w.strong_count() > 0);
        if c.is_empty() {
            *c = Vec::new();
        }
    }

    /// The keys of the cached tables (for tests and diagnostics).
    pub(super) fn keys(&self) -> Vec<K> {
        self.lock().iter().map(|(k, _)| *k).collect()
    }
}
