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
#[cfg(test)]
fn polyline_hit(probe: &IkGroundProbe, points: &[Vec2]) -> Option<IkGroundContact> {
    Segments::of([points]).hit(probe)
}

/// The segments of every [`IkGround`] in the world, sorted by their least x, with the
/// greatest x of each and of all before it: a probe's ray tests only the segments whose x
/// span meets its own.
#[derive(Default)]
pub(super) struct Segments {
    /// Each segment's ends, world units, by their least x.
    ends: Vec<(Vec2, Vec2)>,
    /// Each segment's least x, and the greatest x of it and every segment before it.
    least: Vec<f32>,
    greatest_so_far: Vec<f32>,
}

impl Segments {
    /// The segments of `lines` (polylines, world units).
    fn of<'a>(lines: impl IntoIterator<Item = &'a [Vec2]>) -> Self {
        let mut ends: Vec<(Vec2, Vec2)> = lines
            .into_iter()
            .flat_map(|points| points.windows(2).map(|w| (w[0], w[1])))
            .filter(|(a, b)| a.is_finite() && b.is_finite())
            .collect();
        ends.sort_by(|p, q| p.0.x.min(p.1.x).total_cmp(&q.0.x.min(q.1.x)));
        let least = ends.iter().map(|(a, b)| a.x.min(b.x)).collect();
        let greatest_so_far = ends
            .iter()
            .scan(f32::NEG_INFINITY, |most, (a, b)| {
                *most = most.max(a.x.max(b.x));
                Some(*most)
            })
            .collect();
        Self {
            ends,
            least,
            greatest_so_far,
        }
    }

    /// The nearest place along the probe's ray where a segment meets it.
    fn hit(&self, probe: &IkGroundProbe) -> Option<IkGroundContact> {
        let ray = probe.to - probe.from;
        let (lo, hi) = (probe.from.x.min(probe.to.x), probe.from.x.max(probe.to.x));
        // The segments starting at or before the ray's right end, back to the first whose
        // span (and every one's before it) ends left of the ray's left end.
        let end = self.least.partition_point(|&x| x <= hi);
        (0..end)
            .rev()
            .take_while(|&i| self.greatest_so_far[i] >= lo)
            .filter_map(|i| {
                let (a, b) = self.ends[i];
                cross_segment(probe.from, ray, a, b)
            })
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .map(|(t, normal)| IkGroundContact {
                point: probe.from + ray * t,
                normal,
            })
    }
}

/// Every leg's probe cast against every [`IkGround`]: the nearest hit, or none. The grounds'
/// segments are gathered again only when a ground changed, moved, came or went.
pub(super) fn probe_polylines(
    grounds: Query<(Ref<IkGround>, Ref<GlobalTransform>)>,
    mut removed: RemovedComponents<IkGround>,
    mut legs: Query<(&IkGroundProbe, &mut IkGroundHit)>,
    mut kept: Local<(Segments, usize)>,
) {
    let gone = removed.read().count() > 0;
    let (segments, count) = &mut *kept;
    let changed = grounds
        .iter()
        .any(|(ground, at)| ground.is_changed() || at.is_changed());
    let rebuilt = changed || gone || *count != grounds.iter().len();
    if rebuilt {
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
        *segments = Segments::of(lines.iter().map(Vec::as_slice));
        *count = grounds.iter().len();
    }
    // No grounds (nor did the last just go): a game's own ground writes the hits.
    if *count == 0 && !rebuilt {
        return;
    }
    for (probe, mut hit) in &mut legs {
        hit.set_if_neq(IkGroundHit(segments.hit(probe)));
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
        let hit = polyline_hit(&probe, &points).unwrap();
        assert!((hit.point - Vec2::new(5.0, 5.0)).length() < 1e-4, "{hit:?}");
        let up = Vec2::new(1.0, 1.0).normalize();
        assert!((hit.normal - up).length() < 1e-4, "{hit:?}");
        let beside = IkGroundProbe {
            from: Vec2::new(20.0, 50.0),
            to: Vec2::new(20.0, -50.0),
        };
        assert!(polyline_hit(&beside, &points).is_none());
    }

    #[test]
    fn the_sorted_segments_find_what_every_segment_tried_finds() {
        // A tangled line (overhangs, going back on itself) and slanted rays.
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 40) as f32 / (1u64 << 24) as f32
        };
        let points: Vec<Vec2> = (0..60)
            .map(|_| Vec2::new(next() * 400.0 - 200.0, next() * 100.0))
            .collect();
        let segments = Segments::of([points.as_slice()]);
        for _ in 0..500 {
            let from = Vec2::new(next() * 500.0 - 250.0, 150.0);
            let probe = IkGroundProbe {
                from,
                to: from + Vec2::new(next() * 200.0 - 100.0, -200.0),
            };
            let ray = probe.to - probe.from;
            let every = points
                .windows(2)
                .filter_map(|w| cross_segment(probe.from, ray, w[0], w[1]))
                .min_by(|a, b| a.0.total_cmp(&b.0))
                .map(|(t, _)| probe.from + ray * t);
            assert_eq!(segments.hit(&probe).map(|h| h.point), every, "{probe:?}");
        }
    }
}
