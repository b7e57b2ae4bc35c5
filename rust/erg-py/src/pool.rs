//! Per-call workspaces, so that one object can be used from several threads at once.
//!
//! A call leases a workspace for its duration and gives it back when done; a call made
//! while every workspace is leased (another thread is computing with it, GIL released)
//! gets a new one. The pool's lock is held only to take or return a workspace, never
//! while Python runs or the GIL is released: no call waits for another, none is refused.
//! With one thread the same workspace comes back every call, so nothing is allocated
//! after the first.

use std::mem::ManuallyDrop;
use std::ops::{Deref, DerefMut};
use std::sync::{Mutex, MutexGuard, PoisonError};

/// Workspaces of type `T`, reused across calls.
pub struct Pool<T> {
    free: Mutex<Vec<Box<T>>>,
}

impl<T> Default for Pool<T> {
    fn default() -> Self {
        Pool { free: Mutex::new(Vec::new()) }
    }
}

/// `m` locked; a poisoned lock is still usable (no code holding one of ours can panic
/// half-way through a change).
pub fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

impl<T> Pool<T> {
    /// A free workspace, or a new one from `make`.
    pub fn lease(&self, make: impl FnOnce() -> T) -> Lease<'_, T> {
        let ws = lock(&self.free).pop();
        Lease { pool: self, ws: ManuallyDrop::new(ws.unwrap_or_else(|| Box::new(make()))) }
    }
}

/// A workspace leased from a [`Pool`], returned to it on drop.
pub struct Lease<'a, T> {
    pool: &'a Pool<T>,
    ws: ManuallyDrop<Box<T>>,
}

impl<T> Deref for Lease<'_, T> {
    type Target = T;
    fn deref(&self) -> &T {
        &self.ws
    }
}

impl<T> DerefMut for Lease<'_, T> {
    fn deref_mut(&mut self) -> &mut T {
        &mut self.ws
    }
}

impl<T> Drop for Lease<'_, T> {
    fn drop(&mut self) {
        // Safety: `ws` is taken once, here, and not used afterwards.
        let ws = unsafe { ManuallyDrop::take(&mut self.ws) };
        lock(&self.pool.free).push(ws);
    }
}
