//! Grasp sources other than G-HOP: native baselines that need no learned weights
//! (`heuristic`, `random`) and adapters that read other methods' and datasets' outputs.

pub mod adapters;
pub mod hand_frame;
pub mod heuristic;
pub mod random;

use harness::generate::Registry;

/// Registers the native baselines.
pub fn register(registry: &mut Registry) {
    registry.register(Box::new(heuristic::Heuristic));
    registry.register(Box::new(random::RandomGrasps));
}
