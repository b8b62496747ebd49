//! The resources a game sets to control every chain at once.

use bevy::prelude::*;

/// Pause and single steps for every chain and body, for watching a solver work iteration by
/// iteration.
#[derive(Resource, Debug, Default, Clone, Copy, PartialEq, Eq, Reflect)]
#[reflect(Resource)]
pub struct IkControl {
    /// While paused no chain iterates, except for `steps`. Default: `false`.
    pub paused: bool,
    /// Iterations each chain may still run while paused (spent at the next tick, up to a
    /// chain's own budget). Default: 0.
    pub steps: u32,
}

/// Whether crowds run in SIMD lanes: a performance switch, with the same results either way.
#[derive(Resource, Debug, Default, Clone, Copy, PartialEq, Eq, Reflect)]
#[reflect(Resource)]
pub struct IkLanes {
    /// The tick's runs that fit them (`limit-aware` at full steps with limits on, 3 to 16
    /// joints, no bend, aim or posture) run side by side in SIMD lanes, chains of one shape
    /// together, with the same results, bit for bit, as one at a time; off, every chain runs
    /// on its own. See the crowd benchmark for what each costs. Default: `false`.
    pub enabled: bool,
}

/// How a paced run (a step fraction below 1, which iterates only at ticks) is shown between
/// ticks when the plugin runs in `FixedUpdate`.
#[derive(Resource, Debug, Clone, Copy, PartialEq, Eq, Reflect)]
#[reflect(Resource)]
pub struct IkDisplay {
    /// Show a paced run between its last two ticks' poses by the fixed clock's overstep;
    /// off shows the pose of the last tick. Default: `true` where the plugin solves in
    /// `FixedUpdate`, `false` in any other schedule.
    pub interpolate: bool,
}
