//! The ground a leg stands on, from any source: each leg's probe is a ray the plugin casts
//! down under it each tick ([`IkGroundProbe`]); whatever knows the ground writes where the
//! ray met it ([`IkGroundHit`]). Built in: [`IkGround`], a polyline for games without
//! physics. A game's own system (a physics engine's ray cast) fills the hit in
//! [`IkWalkSystems::Probe`](super::IkWalkSystems::Probe).

use bevy::prelude::*;

/// A ground of straight segments through `points`, in the entity's own space (its
/// `GlobalTransform` places it in the world): every leg's probe is cast against every
/// `IkGround`, the nearest hit along the ray kept. For games without physics.
///
/// ```
/// # use bevy::prelude::*;
/// # use bevy_ik2d::prelude::*;
/// # let mut world = World::new();
/// // Two hills and a flat stretch.
/// world.spawn(IkGround::new([
///     Vec2::new(-400.0, 0.0),
///     Vec2::new(-200.0, 30.0),
///     Vec2::new(0.0, 0.0),
///     Vec2::new(200.0, 40.0),
///     Vec2::new(400.0, 0.0),
/// ]));
/// ```
#[derive(Component, Clone, Debug, Default, PartialEq, Reflect)]
#[reflect(Component, Debug, Clone, PartialEq, Default)]
#[require(Transform)]
pub struct IkGround {
    /// The polyline's points, in order. Default: none (no ground).
    pub points: Vec<Vec2>,
}

impl IkGround {
    /// A ground through `points`.
    pub fn new(points: impl IntoIterator<Item = Vec2>) -> Self {
        Self {
            points: points.into_iter().collect(),
        }
    }
}

/// The ray a leg's probe casts this tick, world units: from `from` towards `to` (written by
/// the plugin in [`IkWalkSystems::Plan`](super::IkWalkSystems::Plan)). Required by
/// [`IkLeg`](super::IkLeg).
#[derive(Component, Clone, Copy, Debug, Default, PartialEq, Reflect)]
#[reflect(Component, Debug, Clone, PartialEq, Default)]
pub struct IkGroundProbe {
    /// Where the ray starts, above the ground it looks for.
    pub from: Vec2,
    /// Where it ends.
    pub to: Vec2,
}

/// Where the ground is on a probe's ray.
#[derive(Clone, Copy, Debug, PartialEq, Reflect)]
#[reflect(Debug, Clone, PartialEq)]
pub struct IkGroundContact {
    /// The point the ray met the ground, world units.
    pub point: Vec2,
    /// The ground's normal there, of length 1, pointing out of the ground (up).
    pub normal: Vec2,
}

/// Where the leg's probe ([`IkGroundProbe`]) met the ground this tick; `None` where it met
/// none. The plugin's [`IkGround`]s write it; a game's own ground writes it in
/// [`IkWalkSystems::Probe`](super::IkWalkSystems::Probe) (the nearest hit along the ray).
/// Required by [`IkLeg`](super::IkLeg). Default: `None`.
#[derive(Component, Clone, Copy, Debug, Default, PartialEq, Reflect)]
#[reflect(Component, Debug, Clone, PartialEq, Default)]
pub struct IkGroundHit(pub Option<IkGroundContact>);

/// Where the segment `a`–`b` meets the ray from `from` along `ray` (a share of it, 0 to 1),
/// and the segment's normal on the side the ray comes from.
fn cross_segment(from: Vec2, ray: Vec2, a: Vec2, b: Vec2) -> Option<(f32, Vec2)> {
    let edge = b - a;
    let denom = ray.perp_dot(edge);
    if denom.abs() <= f32::EPSILON * ray.length() * edge.length() {
        return None;
    }
    let t = (a - from).perp_dot(edge) / denom;
    let u = (a - from).perp_dot(ray) / denom;
    if !(0.0..=1.0).contains(&t) || !(0.0..=1.0).contains(&u) {
        return None;
    }
    let normal = edge.perp().normalize_or_zero();
    let normal = if normal.dot(ray) > 0.0 {
        -normal
    } else {
        normal
    };
    Some((t, normal))
}

/// The nearest place along the probe's ray where `points` (a polyline, world units) meet
/// it.
pub(super) fn polyline_hit(
    probe: &IkGroundProbe,
    points: &[Vec2],
) -> Option<(f32, IkGroundContact)> {
    let ray = probe.to - probe.from;
    points
        .windows(2)
        .filter_map(|w| cross_segment(probe.from, ray, w[0], w[1]))
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(t, normal)| {
            (
                t,
                IkGroundContact {
                    point: probe.from + ray * t,
                    normal,
                },
            )
        })
}

/// Every leg's probe cast against every [`IkGround`]: the nearest hit, or none.
pub(super) fn probe_polylines(
    grounds: Query<(&IkGround, &GlobalTransform)>,
    mut legs: Query<(&IkGroundProbe, &mut IkGroundHit)>,
) {
    if grounds.is_empty() {
        return;
    }
    let lines: Vec<Vec<Vec2>> = grounds
        .iter()
        .map(|(ground, at)| {
            ground
                .points
                .iter()
                .map(|p| at.transform_point(p.extend(0.0)).truncate())
                .collect()
        })
        .collect();
    for (probe, mut hit) in &mut legs {
        let nearest = lines
            .iter()
            .filter_map(|points| polyline_hit(probe, points))
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .map(|(_, contact)| contact);
        hit.set_if_neq(IkGroundHit(nearest));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_ray_down_meets_the_nearest_segment_with_its_upward_normal() {
        let points = [
            Vec2::new(-10.0, 0.0),
            Vec2::new(0.0, 10.0),
            Vec2::new(10.0, 0.0),
        ];
        let probe = IkGroundProbe {
            from: Vec2::new(5.0, 50.0),
            to: Vec2::new(5.0, -50.0),
        };
        let (_, hit) = polyline_hit(&probe, &points).unwrap();
        assert!((hit.point - Vec2::new(5.0, 5.0)).length() < 1e-4, "{hit:?}");
        let up = Vec2::new(1.0, 1.0).normalize();
        assert!((hit.normal - up).length() < 1e-4, "{hit:?}");
        let beside = IkGroundProbe {
            from: Vec2::new(20.0, 50.0),
            to: Vec2::new(20.0, -50.0),
        };
        assert!(polyline_hit(&beside, &points).is_none());
    }
}
