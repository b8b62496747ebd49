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

/// Whether crowds run in SIMD lanes: a performance choice, with the same results either
/// way, bit for bit.
///
/// The runs that fit them (`limit-aware` at full steps with limits on, 3 to 16 joints, no
/// bend, aim or posture) can run side by side in SIMD lanes, chains of one shape (joint
/// count, settings, iterations a tick) together. Lanes pay where many runs of one shape
/// start at once (a crowd of tracking arms) and cost more than they save for a few, so by
/// default the plugin chooses, shape by shape ([`IkLaneMode::Auto`]). See the crowd
/// benchmark for what each costs.
#[derive(Resource, Debug, Clone, Copy, PartialEq, Eq, Reflect)]
#[reflect(Resource)]
pub struct IkLanes {
    /// Which runs go in lanes. Default: [`IkLaneMode::Auto`].
    pub mode: IkLaneMode,
    /// With [`IkLaneMode::Auto`], the runs of one shape that must have started at the last
    /// tick for the runs of that shape starting now to go in lanes. Default:
    /// [`IkLanes::DEFAULT_CROWD`].
    pub crowd: u32,
}

impl IkLanes {
    /// The crowd at which [`IkLaneMode::Auto`] puts a shape's runs in lanes: where the crowd
    /// benchmark's tracking arms run faster in lanes than alone.
    pub const DEFAULT_CROWD: u32 = 4096;

    /// Every run that fits them in lanes.
    pub const ON: Self = Self {
        mode: IkLaneMode::On,
        crowd: Self::DEFAULT_CROWD,
    };

    /// No run in lanes.
    pub const OFF: Self = Self {
        mode: IkLaneMode::Off,
        crowd: Self::DEFAULT_CROWD,
    };
}

impl Default for IkLanes {
    fn default() -> Self {
        Self {
            mode: IkLaneMode::Auto,
            crowd: Self::DEFAULT_CROWD,
        }
    }
}

/// Which runs go in SIMD lanes ([`IkLanes::mode`]).
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq, Reflect)]
pub enum IkLaneMode {
    /// Every chain runs on its own.
    Off,
    /// A run that fits them goes in lanes if at least [`IkLanes::crowd`] runs of its shape
    /// started at the last tick (a chain's first run always does, so that its shape is
    /// counted); any other runs on its own. A run that started in lanes ends there.
    #[default]
    Auto,
    /// Every run that fits them goes in lanes.
    On,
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
