//! The space a lone chain or a body is solved in, as both read it: a world affine (the root
//! joint's parent's, or the body's root's) with one validity check, and the world's targets,
//! poles and aims taken into it.

use bevy::math::Affine3A;
use bevy::prelude::*;

use crate::plugin::components::IkInvalid;
use crate::plugin::goals::IkAimDirection;
use crate::solver::{self, MAX_COORDINATE, Point};

/// A world affine that can be solved in, with its inverse and its scale (world units per
/// unit of the space).
#[derive(Clone, Copy, Debug)]
pub(in crate::plugin) struct SolveSpace {
    pub(in crate::plugin) affine: Affine3A,
    /// The world into the space.
    pub(in crate::plugin) inverse: Affine3A,
    pub(in crate::plugin) scale: f64,
}

impl SolveSpace {
    /// `affine` as a space to solve in, or why it is not one: not finite, or a zero,
    /// non-finite or flattening scale (no inverse). Checked before any point is taken into
    /// it, so that a status names the cause rather than the target, pole or aim it spoils.
    pub(in crate::plugin) fn of(affine: Affine3A) -> Result<Self, IkInvalid> {
        if !affine.is_finite() {
            return Err(IkInvalid::FrameNotFinite);
        }
        let scale = f64::from(Vec3::from(affine.matrix3.x_axis).length());
        if !(scale.is_finite() && scale > 0.0) || affine.matrix3.determinant() == 0.0 {
            return Err(IkInvalid::FrameScale);
        }
        Ok(Self {
            affine,
            inverse: affine.inverse(),
            scale,
        })
    }

    /// A world point in the space.
    pub(in crate::plugin) fn point(&self, world: Vec2) -> Point {
        let local = self.inverse.transform_point3(world.extend(0.0)).as_dvec3();
        Point::new(local.x, local.y)
    }

    /// A world direction's heading in the space (radians from +x, counter-clockwise), or
    /// [`IkInvalid::AimNotFinite`] where it has none.
    pub(in crate::plugin) fn heading(&self, world: Vec2) -> Result<f64, IkInvalid> {
        let local = self.inverse.transform_vector3(world.extend(0.0)).as_dvec3();
        if !(local.is_finite() && local.truncate().length() > 0.0) {
            return Err(IkInvalid::AimNotFinite);
        }
        Ok(solver::heading(Point::new(local.x, local.y)))
    }
}

/// The world direction an aim asks for: its angle's, or the +x axis of the entity it
/// follows (`world` reads that entity's world affine; `None` when it cannot be read).
pub(in crate::plugin) fn aim_direction(
    direction: IkAimDirection,
    world: impl FnOnce(Entity) -> Option<Affine3A>,
) -> Option<Vec2> {
    match direction {
        IkAimDirection::Angle(angle) => Some(Vec2::from_angle(angle)),
        IkAimDirection::RotationOf(e) => world(e).map(|affine| {
            let (_, rotation, _) = affine.to_scale_rotation_translation();
            (rotation * Vec3::X).truncate()
        }),
    }
}

/// `point` (a target in a space) as a run takes it: finite and within [`MAX_COORDINATE`],
/// else [`IkInvalid::TargetNotFinite`] naming `written` (the point the game wrote, where it
/// wrote one) or the point itself.
pub(in crate::plugin) fn checked_target(
    point: Point,
    written: Option<Vec2>,
) -> Result<Point, IkInvalid> {
    if point.is_finite() && point.x.abs() <= MAX_COORDINATE && point.y.abs() <= MAX_COORDINATE {
        return Ok(point);
    }
    let shown = written.unwrap_or(Vec2::new(point.x as f32, point.y as f32));
    Err(IkInvalid::TargetNotFinite {
        x: shown.x,
        y: shown.y,
    })
}
