//! A body that follows its feet: its height and tilt taken from where its legs stand, eased
//! and rate-limited, each tick after the legs' steps and before the IK solves (so that the
//! feet, planted in the world, stay where they are while the body moves over them).

use bevy::prelude::*;

use super::ground::IkGroundHit;
use super::legs::{IkLeg, IkStep};
use crate::plugin::body::IkBodyChains;

/// A body that rides on its legs: on an [`IkBody`](crate::plugin::IkBody) whose chains carry
/// [`IkLeg`]s. Each tick the plugin fits a line through the ground its feet stand on
/// (planted feet where they stand, stepping ones where they will land), in the space of the
/// body's parent (the world, without one), and eases the body's `Transform` towards
/// `height` above that line, tilted with it: it writes the translation's y and the rotation
/// about z, and leaves the x to the game. A game that moves its creature by physics makes
/// the body a child of its physics body; one that moves it by hand writes only `x`.
///
/// ```
/// # use bevy::prelude::*;
/// # use bevy_ik2d::prelude::*;
/// # let mut world = World::new();
/// // A body riding 90 over its feet, tilting with half the slope they stand on.
/// world.spawn((IkBody::default(), IkRide { height: 90.0, tilt: 0.5, ..IkRide::default() }));
/// ```
#[derive(Component, Clone, Copy, Debug, PartialEq, Reflect)]
#[reflect(Component, Debug, Clone, PartialEq, Default)]
pub struct IkRide {
    /// How high, world units, the body's origin rides over the line through its feet.
    /// Default: 80.
    pub height: f32,
    /// The share of that line's slope the body tilts with: 0 keeps it level, 1 tilts it as
    /// far. Default: 1.
    pub tilt: f32,
    /// The most the body tilts either way, radians. Default: 0.8 (about 46°).
    pub max_tilt: f32,
    /// Seconds the body takes to go about two thirds of the way to where its feet ask it to
    /// be (easing out the jump when a foot lands), ≥ 0; 0 goes there at once, within the
    /// rate limits. Default: 0.12.
    pub ease: f32,
    /// The fastest the body rises or sinks, world units a second. Default: 400.
    pub max_speed: f32,
    /// The fastest it turns, radians a second. Default: 3.
    pub max_turn: f32,
    /// The least, world units, the body's origin keeps above the highest ground its legs'
    /// probes found this tick (the ground under and ahead of its feet' rest spots), over
    /// the line through its feet: on a crest, or before a step up. Default: 30.
    pub clearance: f32,
}

impl Default for IkRide {
    fn default() -> Self {
        Self {
            height: 80.0,
            tilt: 1.0,
            max_tilt: 0.8,
            ease: 0.12,
            max_speed: 400.0,
            max_turn: 3.0,
            clearance: 30.0,
        }
    }
}

/// The line `y = at + slope x` through `points` by least squares, in their space; a level
/// line through their mean where they share (about) one x; none for no points.
fn fit(points: &[Vec2]) -> Option<(f32, f32)> {
    if points.is_empty() {
        return None;
    }
    let n = points.len() as f32;
    let mean = points.iter().copied().sum::<Vec2>() / n;
    let (mut sxx, mut sxy) = (0.0, 0.0);
    for p in points {
        let d = *p - mean;
        sxx += d.x * d.x;
        sxy += d.x * d.y;
    }
    let slope = if sxx > 1e-6 { sxy / sxx } else { 0.0 };
    Some((mean.y - slope * mean.x, slope))
}

/// Where a foot stands for the body's ride: its plant, or where it lands.
fn stands(step: &IkStep) -> Option<Vec2> {
    match *step {
        IkStep::Planted { at, .. } => Some(at),
        IkStep::Stepping { to, .. } => Some(to),
        IkStep::Lifted => None,
    }
}

/// `now` moved towards `wanted` over `dt`: eased by `ease` seconds, at most `rate` a second.
fn approach(now: f32, wanted: f32, (ease, rate, dt): (f32, f32, f32)) -> f32 {
    let share = if ease > 0.0 {
        1.0 - (-dt / ease).exp()
    } else {
        1.0
    };
    let most = rate.max(0.0) * dt;
    now + ((wanted - now) * share).clamp(-most, most)
}

/// Each riding body eased towards the line through its feet.
pub(super) fn ride(
    time: Res<Time>,
    mut bodies: Query<(&IkRide, &IkBodyChains, &mut Transform, Option<&ChildOf>)>,
    parents: Query<&GlobalTransform>,
    legs: Query<(&IkStep, &IkGroundHit), With<IkLeg>>,
    mut feet: Local<Vec<Vec2>>,
) {
    let dt = time.delta_secs();
    for (ride, chains, mut transform, parent) in &mut bodies {
        // The feet in the parent's space (the world's, without one).
        let into = parent
            .and_then(|p| parents.get(p.parent()).ok())
            .map_or(bevy::math::Affine3A::IDENTITY, |g| g.affine().inverse());
        let local = |p: Vec2| into.transform_point3(p.extend(0.0)).truncate();
        feet.clear();
        feet.extend(
            chains
                .iter()
                .filter_map(|c| legs.get(c).ok().and_then(|(step, _)| stands(step)))
                .map(local)
                .filter(|p| p.is_finite()),
        );
        let Some((at, slope)) = fit(&feet) else {
            continue;
        };
        let highest = chains
            .iter()
            .filter_map(|c| legs.get(c).ok().and_then(|(_, hit)| hit.0))
            .map(|hit| local(hit.point).y)
            .filter(|y| y.is_finite())
            .fold(f32::NEG_INFINITY, f32::max);
        // The line's slope within the steepest tilt, so that feet close together do not
        // throw the body far up or down.
        let steepest = ride.max_tilt.abs().min(1.5).tan();
        let x = transform.translation.x;
        let mean = feet.iter().map(|p| p.x).sum::<f32>() / feet.len() as f32;
        let at = at + slope * mean;
        let slope = slope.clamp(-steepest, steepest);
        let height = (at + slope * (x - mean) + ride.height).max(highest + ride.clearance);
        let tilt = slope.atan() * ride.tilt;
        if !(height.is_finite() && tilt.is_finite()) {
            continue;
        }
        let y = approach(
            transform.translation.y,
            height,
            (ride.ease, ride.max_speed, dt),
        );
        let (turned, ..) = transform.rotation.to_euler(EulerRot::ZYX);
        let turned = approach(turned, tilt, (ride.ease, ride.max_turn, dt));
        let next = (y, Quat::from_rotation_z(turned));
        if (transform.translation.y, transform.rotation) != next {
            transform.translation.y = next.0;
            transform.rotation = next.1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_line_through_the_feet_and_a_level_one_through_one_x() {
        let (at, slope) = fit(&[Vec2::new(-10.0, 0.0), Vec2::new(10.0, 10.0)]).unwrap();
        assert!((at - 5.0).abs() < 1e-5 && (slope - 0.5).abs() < 1e-6);
        assert_eq!(fit(&[Vec2::new(3.0, 7.0)]), Some((7.0, 0.0)));
        assert_eq!(fit(&[]), None);
    }

    #[test]
    fn approach_eases_and_keeps_to_its_rate() {
        // Eased: a share of the way; limited: no more than the rate allows.
        let eased = approach(0.0, 10.0, (0.1, 1000.0, 0.1));
        assert!((eased - 10.0 * (1.0 - (-1.0f32).exp())).abs() < 1e-4);
        assert_eq!(approach(0.0, 10.0, (0.0, 20.0, 0.1)), 2.0);
        assert_eq!(approach(0.0, 10.0, (0.0, 20.0, 1.0)), 10.0);
    }
}
