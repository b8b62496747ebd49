//! Debug drawing for any game, on Bevy's gizmos: add [`IkGizmosPlugin`] beside
//! [`IkPlugin`](super::IkPlugin) (and Bevy's `GizmoPlugin`, which `DefaultPlugins` has) and
//! every chain is drawn as the IK sees it, in its own [`IkGizmos`] config group a game turns on
//! and off:
//!
//! ```no_run
//! use bevy::prelude::*;
//! use bevy_ik2d::prelude::*;
//!
//! fn toggle(keys: Res<ButtonInput<KeyCode>>, mut store: ResMut<GizmoConfigStore>) {
//!     if keys.just_pressed(KeyCode::KeyG) {
//!         let (config, _) = store.config_mut::<IkGizmos>();
//!         config.enabled = !config.enabled;
//!     }
//! }
//!
//! App::new()
//!     .add_plugins((DefaultPlugins, IkPlugin::default(), IkGizmosPlugin))
//!     .add_systems(Update, toggle)
//!     .run();
//! ```
//!
//! Drawn from the chain's shown pose in its solver's frame, so the bones are the IK's pose
//! (with an [`IkWeight`](super::IkWeight) below 1 the sprites show a blend of it
//! and the animation). A body ([`IkBody`](super::IkBody)) is drawn as its tree of bones, and
//! each of its goals as a line from the effector to the target in its chain's status colour,
//! with one ring round the target for each priority level (level 0: one ring, the highest
//! priority; level 2: three).

use bevy::prelude::*;

use super::body::IkBodySolver;
use super::components::{IkState, IkStatus};
use super::goals::IkSoftReach;
use super::sets::IkSystems;
use super::state::IkChainSolver;
use super::walk::{IkGroundHit, IkGroundProbe, IkLeg, IkStep};
use crate::solver::{self, Point, Solve};

/// The config group of the IK's debug gizmos, with what to draw (all on by default). Toggle
/// all of it with `GizmoConfigStore::config_mut::<IkGizmos>().0.enabled`.
#[derive(Clone, Debug, Reflect, GizmoConfigGroup)]
#[reflect(Clone, Default)]
pub struct IkGizmos {
    /// Each chain's bones (root to end effector) and joints, coloured by its status.
    /// Default: `true`.
    pub bones: bool,
    /// Each limited joint's range as an arc around it, with a tick at its current angle.
    /// Default: `true`.
    pub limits: bool,
    /// The target (a cross; with a soft reach, the point the run reaches for as a ring), its
    /// orientation goal as an arrow, and the pole as a ring. Default: `true`.
    pub targets: bool,
    /// The reach: a circle around the root joint as long as the straightened chain.
    /// Default: `true`.
    pub reach: bool,
    /// Each leg's ground probe (a faint ray, its hit as a short line along the normal) and
    /// its foothold: a ring where it is planted, the arc's landing while it steps, coloured
    /// by its gait group. Default: `true`.
    pub legs: bool,
}

impl Default for IkGizmos {
    fn default() -> Self {
        Self {
            bones: true,
            limits: true,
            targets: true,
            reach: true,
            legs: true,
        }
    }
}

/// Draws every chain with Bevy's gizmos in `PostUpdate`, after the IK's display: see the
/// module's documentation.
pub struct IkGizmosPlugin;

impl Plugin for IkGizmosPlugin {
    fn build(&self, app: &mut App) {
        app.init_gizmo_group::<IkGizmos>()
            .register_type::<IkGizmos>()
            .add_systems(
                PostUpdate,
                (draw_chains, draw_bodies, draw_legs).after(IkSystems::Display),
            );
    }
}

/// Draws each leg's probe, its hit and its foothold (see [`IkGizmos::legs`]).
fn draw_legs(
    mut gizmos: Gizmos<IkGizmos>,
    legs: Query<(&IkLeg, &IkGroundProbe, &IkGroundHit, &IkStep)>,
) {
    if !gizmos.config_ext.legs {
        return;
    }
    for (leg, probe, hit, step) in &legs {
        let colour = Color::hsl(40.0 + 137.5 * f32::from(leg.group), 0.8, 0.6);
        gizmos.line_2d(probe.from, probe.to, colour.with_alpha(0.2));
        if let Some(contact) = hit.0 {
            gizmos.line_2d(contact.point, contact.point + contact.normal * 12.0, colour);
        }
        match *step {
            IkStep::Planted { at, .. } => {
                gizmos.circle_2d(Isometry2d::from_translation(at), 6.0, colour);
            }
            IkStep::Stepping { from, to, .. } => {
                gizmos.line_2d(from, to, colour.with_alpha(0.35));
                gizmos.circle_2d(
                    Isometry2d::from_translation(to),
                    4.0,
                    colour.with_alpha(0.6),
                );
            }
            IkStep::Lifted => {}
        }
    }
}

/// The colour a chain is drawn in: how its run stands.
pub fn status_color(status: &IkStatus) -> Color {
    match status.state {
        IkState::Idle => Color::srgb(0.6, 0.6, 0.65),
        IkState::Moving if status.speed_limited => Color::srgb(0.35, 0.7, 1.0),
        IkState::Moving => Color::srgb(1.0, 0.85, 0.2),
        IkState::Reached => Color::srgb(0.3, 0.9, 0.4),
        IkState::BestEffort { .. } => Color::srgb(1.0, 0.5, 0.15),
        IkState::Invalid(_) => Color::srgb(1.0, 0.15, 0.2),
    }
}

/// Points on the arc around `centre` of `radius` from heading `from` to `to` (radians
/// counter-clockwise from +y, the solver's headings), in the chain's frame.
fn arc_points(centre: Point, radius: f64, from: f64, to: f64) -> impl Iterator<Item = Point> {
    let steps = ((to - from).abs() / 0.1).ceil().clamp(2.0, 64.0) as u32;
    (0..=steps).map(move |k| {
        let h = from + (to - from) * f64::from(k) / f64::from(steps);
        centre + solver::direction(h) * radius
    })
}

/// Draws each chain: see [`IkGizmos`] for what.
fn draw_chains(
    mut gizmos: Gizmos<IkGizmos>,
    chains: Query<(Has<IkSoftReach>, &IkChainSolver, &IkStatus)>,
    mut pivots: Local<Vec<Point>>,
) {
    let config = gizmos.config_ext.clone();
    for (soft, solver, status) in &chains {
        let geometry = &solver.chain;
        let angles = &solver.shown[..];
        if geometry.is_empty() || angles.len() < geometry.len() {
            continue;
        }
        pivots.resize(geometry.len(), Point::ZERO);
        let tip = geometry.pivots(angles, &mut pivots);
        let color = status_color(status);
        // Sizes in the frame's units: a joint's ring is a fortieth of the reach.
        let ring = geometry.reach() * 0.025;
        let drawn = DrawnChain {
            solver,
            pivots: &pivots,
            color,
            faint: color.with_alpha(0.35),
            ring,
            world_ring: (ring * solver.scale) as f32,
        };
        if config.bones {
            drawn.bones(&mut gizmos, tip);
        }
        if config.limits {
            drawn.limits(&mut gizmos);
        }
        if config.reach {
            let steps = arc_points(geometry.base, geometry.reach(), 0.0, std::f64::consts::TAU);
            gizmos.linestrip_2d(steps.map(|p| drawn.world(p)), drawn.faint);
        }
        // A chain without a target, or with one the plugin refused (NaN), has none to draw.
        if config.targets && status.state != IkState::Idle && solver.goal.is_finite() {
            drawn.goals(&mut gizmos, soft);
        }
    }
}

/// A chain as [`draw_chains`] draws it: its solver, its pivots in the pose shown, its
/// colours, and its joint ring's radius in the frame's units and in the world's.
struct DrawnChain<'a> {
    solver: &'a IkChainSolver,
    pivots: &'a [Point],
    color: Color,
    faint: Color,
    ring: f64,
    world_ring: f32,
}

impl DrawnChain<'_> {
    fn world(&self, p: Point) -> Vec2 {
        self.solver.to_world(p.into())
    }

    /// The links from pivot to pivot and on to the `tip`, and a ring at every joint.
    fn bones(&self, gizmos: &mut Gizmos<IkGizmos>, tip: Point) {
        let mut at = self.pivots.iter().copied().chain([tip]);
        let mut from = at.next().map(|p| self.world(p));
        for p in at {
            let to = self.world(p);
            if let Some(from) = from {
                gizmos.line_2d(from, to, self.color);
            }
            from = Some(to);
        }
        for &p in self.pivots {
            let at = Isometry2d::from_translation(self.world(p));
            gizmos.circle_2d(at, self.world_ring, self.color);
        }
    }

    /// Each limited joint's range as an arc about it, and a tick where the joint stands.
    fn limits(&self, gizmos: &mut Gizmos<IkGizmos>) {
        let angles = &self.solver.shown;
        let ring = self.ring;
        let mut heading = 0.0;
        for (i, link) in self.solver.chain.links.iter().enumerate() {
            let limits = link.limits;
            let parent = heading;
            heading += angles[i];
            if !(limits.min.is_finite() && limits.max.is_finite()) {
                continue;
            }
            let pivot = self.pivots[i];
            let points = arc_points(pivot, 3.0 * ring, parent + limits.min, parent + limits.max);
            gizmos.linestrip_2d(points.map(|p| self.world(p)), self.faint);
            let now = solver::direction(heading);
            gizmos.line_2d(
                self.world(pivot + now * (2.2 * ring)),
                self.world(pivot + now * (3.8 * ring)),
                Color::WHITE,
            );
        }
    }

    /// The goal as a cross, the eased target of a `soft` reach as a ring, the aim as an
    /// arrow and the pole as a larger ring.
    fn goals(&self, gizmos: &mut Gizmos<IkGizmos>, soft: bool) {
        let solver = self.solver;
        let (color, faint, world_ring) = (self.color, self.faint, self.world_ring);
        let goal = self.world(solver.goal);
        let cross = 2.0 * world_ring;
        gizmos.line_2d(goal - Vec2::splat(cross), goal + Vec2::splat(cross), color);
        gizmos.line_2d(
            goal + Vec2::new(-cross, cross),
            goal + Vec2::new(cross, -cross),
            color,
        );
        let target = solver.run.target();
        if soft && target != solver.goal && target.is_finite() {
            let at = Isometry2d::from_translation(self.world(target));
            gizmos.circle_2d(at, world_ring, faint);
        }
        if let Some(aim) = solver.aim {
            let along = solver::direction(aim.heading) * (0.2 * solver.chain.reach());
            gizmos.arrow_2d(goal, self.world(solver.goal + along), color);
        }
        if let solver::Bend::Toward(pole) = solver.bend
            && pole.is_finite()
        {
            let at = Isometry2d::from_translation(self.world(pole));
            gizmos.circle_2d(at, 1.5 * world_ring, faint);
        }
    }
}

/// Draws each body: its bones, and each goal from effector to target with its priority as
/// rings (see the module's documentation).
fn draw_bodies(
    mut gizmos: Gizmos<IkGizmos>,
    bodies: Query<&IkBodySolver>,
    statuses: Query<&IkStatus>,
) {
    let config = gizmos.config_ext.clone();
    for solver in &bodies {
        let bones = solver.bones();
        // Rings a fiftieth of the body's span.
        let span = bones
            .iter()
            .map(|(a, b)| a.distance(*b))
            .sum::<f32>()
            .max(1.0);
        let ring = span / 50.0;
        if config.bones {
            for &(from, to) in &bones {
                gizmos.line_2d(from, to, Color::srgb(0.8, 0.8, 0.85));
            }
            for p in solver.joint_points() {
                gizmos.circle_2d(Isometry2d::from_translation(p), ring * 0.5, Color::WHITE);
            }
        }
        if config.targets {
            for (chain, level, effector, target) in solver.goal_points() {
                let color = statuses.get(chain).map_or(Color::WHITE, status_color);
                gizmos.line_2d(effector, target, color.with_alpha(0.6));
                for k in 0..=u32::from(level.min(4)) {
                    gizmos.circle_2d(
                        Isometry2d::from_translation(target),
                        ring * (1.0 + 0.6 * k as f32),
                        color,
                    );
                }
            }
        }
    }
}
