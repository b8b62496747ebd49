//! Creatures that walk on any ground: [`IkLeg`]s that find the ground under them and step by
//! themselves, in gait groups ([`legs`]), over ground from any source ([`ground`]). Each
//! tick, before the IK's own stages, in [`IkWalkSystems`] order: the legs' probes planned,
//! the ground found along them, the legs' steps taken, the bodies eased over their feet.

#[cfg(feature = "avian")]
pub(super) mod avian;
pub(super) mod ground;
pub(super) mod legs;
pub(super) mod ride;

use bevy::ecs::intern::Interned;
use bevy::ecs::schedule::ScheduleLabel;
use bevy::prelude::*;

#[cfg(feature = "avian")]
pub use avian::IkAvianGround;
pub use ground::{IkGround, IkGroundContact, IkGroundHit, IkGroundProbe};
pub use legs::{IkLeg, IkStep};
pub use ride::IkRide;

use crate::plugin::sets::IkSystems;

/// The walking stages of a tick, chained before [`IkSystems::Prepare`] in the plugin's
/// schedule.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum IkWalkSystems {
    /// Each leg's probe placed: the ray along which the ground is looked for this tick
    /// ([`IkGroundProbe`]).
    Plan,
    /// The ground found along each probe ([`IkGroundHit`]): the plugin's [`IkGround`]s,
    /// avian2d's colliders for a leg with `IkAvianGround` (feature `avian`), and a game's
    /// own ground (another engine's ray cast) in a system of its own here.
    Probe,
    /// Each leg's step taken on or started, its chain's target set ([`IkStep`]).
    Step,
    /// Each riding body ([`IkRide`]) eased towards the line through its feet.
    Ride,
}

/// The walking stages in `schedule`.
pub(super) fn plugin(app: &mut App, schedule: Interned<dyn ScheduleLabel>) {
    app.register_type::<IkGround>()
        .register_type::<IkGroundProbe>()
        .register_type::<IkGroundHit>()
        .register_type::<IkLeg>()
        .register_type::<IkStep>()
        .register_type::<IkRide>()
        .configure_sets(
            schedule,
            (
                IkWalkSystems::Plan,
                IkWalkSystems::Probe,
                IkWalkSystems::Step,
                IkWalkSystems::Ride,
            )
                .chain()
                .before(IkSystems::Prepare),
        )
        .add_systems(
            schedule,
            // A game without legs, probes or riding bodies pays nothing for them.
            (
                legs::plan_probes
                    .in_set(IkWalkSystems::Plan)
                    .run_if(any_with_component::<IkLeg>),
                ground::probe_polylines
                    .in_set(IkWalkSystems::Probe)
                    .run_if(any_with_component::<IkGroundProbe>),
                legs::step_legs
                    .in_set(IkWalkSystems::Step)
                    .run_if(any_with_component::<IkLeg>),
                ride::ride
                    .in_set(IkWalkSystems::Ride)
                    .run_if(any_with_component::<IkRide>),
            ),
        );
    // What each frame shows: no foot called planted that its chain does not hold there.
    app.add_systems(
        PostUpdate,
        legs::settle_plants
            .run_if(any_with_component::<IkLeg>)
            .after(IkSystems::Frame)
            .before(TransformSystems::Propagate),
    );
    // After the polylines: an avian leg's hit is its colliders'.
    #[cfg(feature = "avian")]
    app.add_systems(
        schedule,
        avian::probe_colliders
            .in_set(IkWalkSystems::Probe)
            .run_if(any_with_component::<IkGroundProbe>)
            .after(ground::probe_polylines),
    );
}
