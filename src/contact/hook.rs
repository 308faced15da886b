//! Where the contact law meets rapier: a [`PhysicsHooks`] implementation.
//!
//! In `dem` mode rapier's broad and narrow phase are only the pair finder: every manifold the
//! narrow phase produces (pairs touching or within the prediction distance, i.e. the skin)
//! reaches `modify_solver_contacts`, which records the pair and clears its solver contacts, so
//! rapier's impulse solver never acts. rapier calls the hook on its worker threads, hence the
//! mutex.

use rapier3d_f64::prelude::*;
use std::sync::Mutex;

/// Collects candidate particle pairs (collider user data = particle index) during one
/// rapier collision-detection pass.
#[derive(Default)]
pub struct PairFinderHook {
    pairs: Mutex<Vec<(u32, u32)>>,
}

impl PairFinderHook {
    /// The pairs seen since the last call, each once as (lower, higher) index, sorted so that
    /// forces are summed in a deterministic order.
    pub fn take_sorted_pairs(&self) -> Vec<(u32, u32)> {
        let mut pairs = std::mem::take(&mut *self.pairs.lock().expect("pair list lock poisoned"));
        pairs.sort_unstable();
        pairs.dedup();
        pairs
    }
}

impl PhysicsHooks for PairFinderHook {
    fn modify_solver_contacts(&self, context: &mut ContactModificationContext) {
        let i = context.colliders[context.collider1].user_data as u32;
        let j = context.colliders[context.collider2].user_data as u32;
        if let Some(manifold) = context.rigid_mut() {
            if !manifold.manifold.points.is_empty() {
                self.pairs
                    .lock()
                    .expect("pair list lock poisoned")
                    .push((i.min(j), i.max(j)));
            }
            manifold.solver_contacts.clear();
        }
    }
}
