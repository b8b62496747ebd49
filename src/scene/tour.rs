//! The figure-eight tour: the star moving along a figure-eight around where it was put, every
//! tick, so that a person watches a method track a moving target (under the speed limit);
//! and the trail the main arm's tip leaves behind it.

use std::collections::VecDeque;

use bevy::prelude::*;

use super::{Arm, MainArm, SceneSystems, target_point};
use bevy_ik2d::plugin::{IkChain, IkChainSolver, IkTarget};

pub(super) fn plugin(app: &mut App) {
    app.init_resource::<FigureEight>()
        .init_resource::<TipTrail>()
        .add_systems(FixedUpdate, drive_tour.in_set(SceneSystems::Requests))
        .add_systems(Update, record_trail);
}

/// The star's tour along a figure-eight (Gerono's lemniscate) around `centre`.
#[derive(Resource, Debug, Clone, Copy, PartialEq, Reflect)]
#[reflect(Resource)]
pub struct FigureEight {
    /// Whether the star tours; switched on, it tours around where it stands.
    pub on: bool,
    /// The middle of the eight, world units (the star's place when the tour began).
    pub centre: Vec2,
    /// Half the eight's width, world units (its height is half its width).
    pub half_width: f32,
    /// Seconds a loop takes.
    pub period: f32,
    /// Where on the loop the star is, radians (one loop per 2π).
    pub phase: f32,
}

impl Default for FigureEight {
    fn default() -> Self {
        Self {
            on: false,
            centre: Vec2::ZERO,
            half_width: 0.6,
            period: 4.0,
            phase: 0.0,
        }
    }
}

impl FigureEight {
    /// The point at `phase` on the eight.
    pub fn point(&self, phase: f32) -> Vec2 {
        self.centre
            + Vec2::new(
                self.half_width * phase.sin(),
                0.5 * self.half_width * (2.0 * phase).sin(),
            )
    }

    /// Switches the tour on around `star` (from its start, which is the star itself), or
    /// off where the star stands.
    pub fn toggle(&mut self, star: Option<Vec2>) {
        self.on = !self.on;
        if self.on {
            self.centre = star.unwrap_or(self.centre);
            self.phase = 0.0;
        }
    }
}

/// Where the main arm's tip has been, newest last, while the tour runs (a few seconds).
#[derive(Resource, Debug, Clone, Default, PartialEq)]
pub struct TipTrail(pub VecDeque<Vec2>);

/// Points the trail keeps: three seconds at 60 frames a second.
const TRAIL_POINTS: usize = 180;

/// Moves every arm's target along the eight by this tick's time. The targets are set
/// directly, as a game moves a target, so that each arm follows it from where its solver
/// is heading rather than starting over from its shown pose.
fn drive_tour(
    time: Res<Time>,
    mut tour: ResMut<FigureEight>,
    mut arms: Query<&mut IkChain, With<Arm>>,
) {
    if !tour.on {
        return;
    }
    let period = if tour.period > 0.05 {
        tour.period
    } else {
        0.05
    };
    tour.phase =
        (tour.phase + std::f32::consts::TAU * time.delta_secs() / period) % std::f32::consts::TAU;
    let at = tour.point(tour.phase);
    for mut chain in &mut arms {
        if chain.target != IkTarget::Point(at) {
            chain.target = IkTarget::Point(at);
        }
    }
}

/// Adds the main arm's tip to the trail each frame while the tour runs; clears it when it
/// stops.
fn record_trail(
    tour: Res<FigureEight>,
    mut trail: ResMut<TipTrail>,
    arms: Query<(&IkChainSolver, &IkChain), MainArm>,
) {
    if !tour.on {
        if !trail.0.is_empty() {
            trail.0.clear();
        }
        return;
    }
    let Some((solver, chain)) = arms.iter().next() else {
        return;
    };
    if target_point(chain).is_none() {
        return;
    }
    if trail.0.len() >= TRAIL_POINTS {
        trail.0.pop_front();
    }
    trail.0.push_back(solver.tip_world());
}
