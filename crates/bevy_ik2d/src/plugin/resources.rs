//! The resources a game sets to control every chain at once.

use bevy::prelude::*;

/// Pause and single steps for every chain, for watching a solver work iteration by
/// iteration.
#[derive(Resource, Debug, Default, Clone, Copy, PartialEq, Eq, Reflect)]
#[reflect(Resource)]
pub struct IkControl {
    /// While paused no chain iterates, except for `steps`.
    pub paused: bool,
    /// Iterations each chain may still run while paused (spent at the next tick, up to a
    /// chain's own budget).
    pub steps: u32,
}

/// Whether the display blends between the last two ticks (the plugin runs in
/// `FixedUpdate`), and how far.
#[derive(Resource, Debug, Clone, Copy, PartialEq, Eq, Reflect)]
#[reflect(Resource)]
pub struct IkDisplay {
    /// Blend each joint's shown angle between the last two fixed ticks by the fixed
    /// clock's overstep; off shows the angle of the last tick.
    pub smoothing: bool,
}
