//! The ground from avian2d's colliders (feature `avian`): a leg with [`IkAvianGround`] casts
//! its probe's ray into avian's spatial query, through the collision layers and excluded
//! entities of its filter, the nearest hit written as the leg's [`IkGroundHit`].

use avian2d::prelude::{SpatialQuery, SpatialQueryFilter};
use bevy::prelude::*;

use super::ground::{IkGroundContact, IkGroundHit, IkGroundProbe};

/// A leg's ground from avian2d's colliders: on the chain beside its
/// [`IkLeg`](super::IkLeg), the filter its probe's ray is cast with (the ground's collision
/// layers; the creature's own colliders excluded). Needs avian's `PhysicsPlugins` (or its
/// spatial query) in the app; without them the leg finds no ground. Default: every layer,
/// no entity excluded.
///
/// ```
/// # use avian2d::prelude::*;
/// # use bevy_ik2d::prelude::*;
/// // Stand only on what is in the first collision layer.
/// let ground = IkAvianGround {
///     filter: SpatialQueryFilter::from_mask(LayerMask(0b1)),
/// };
/// # let _ = ground;
/// ```
#[derive(Component, Clone, Debug, Default)]
pub struct IkAvianGround {
    /// What the probe's ray may hit. Default: `SpatialQueryFilter::default()`.
    pub filter: SpatialQueryFilter,
}

/// Each avian leg's probe cast into avian's spatial query: the nearest hit, solid (a ray
/// that starts inside a collider hits where it starts).
pub(super) fn probe_colliders(
    spatial: Option<SpatialQuery>,
    mut legs: Query<(&IkGroundProbe, &IkAvianGround, &mut IkGroundHit)>,
) {
    for (probe, ground, mut hit) in &mut legs {
        let ray = probe.to - probe.from;
        let found = match (&spatial, Dir2::new(ray)) {
            (Some(spatial), Ok(direction)) => spatial
                .cast_ray(probe.from, direction, ray.length(), true, &ground.filter)
                .map(|h| IkGroundContact {
                    point: probe.from + *direction * h.distance,
                    normal: h.normal.normalize_or_zero(),
                }),
            _ => None,
        };
        hit.set_if_neq(IkGroundHit(found));
    }
}
