//! What the window draws: the letterboxed canvas, a grid, the links (blue polygons with a
//! green envelope), joint pivots and the target star. Windowed runs only.

use bevy::asset::RenderAssetUsages;
use bevy::camera::ScalingMode;
use bevy::mesh::{Indices, PrimitiveTopology};
use bevy::prelude::*;
use bevy::window::PrimaryWindow;

pub mod reach_map;

pub use reach_map::{MAP_CELLS, ReachMap};

use crate::controls;
use crate::input::{UiLayout, canvas_viewport};
use crate::scene::{Canvas, FigureEight, LinkShape, MainArm, TargetMarker, TipTrail};
use bevy_ik2d::plugin::{
    IkAim, IkAimDirection, IkBend, IkChain, IkChainSolver, IkGizmos, IkGizmosPlugin, IkJoint,
    IkTarget,
};
use bevy_ik2d::solver::{Point, manipulability};

pub(super) fn plugin(app: &mut App) {
    reach_map::plugin(app);
    // The plugin's debug gizmos, off until G turns them on.
    app.add_plugins(IkGizmosPlugin).insert_gizmo_config(
        IkGizmos::default(),
        GizmoConfig {
            enabled: false,
            ..default()
        },
    );
    app.insert_resource(ClearColor(LETTERBOX))
        .init_resource::<Antialiasing>()
        .init_resource::<Overlays>()
        .add_systems(Startup, spawn_camera)
        .add_systems(
            Update,
            (
                fit_camera_to_canvas,
                fill_canvas,
                draw_canvas,
                dress_links,
                dress_targets,
            ),
        )
        // After propagation, so the overlays sit on the links as drawn this frame.
        .add_systems(
            PostUpdate,
            (draw_overlays, draw_goals, draw_tour).after(TransformSystems::Propagate),
        );
}

/// Outside the canvas square.
const LETTERBOX: Color = Color::srgb(0.055, 0.058, 0.07);
/// The canvas square.
const CANVAS_FILL: Color = Color::srgb(0.11, 0.12, 0.145);
const GRID: Color = Color::srgb(0.19, 0.205, 0.24);
const AXES: Color = Color::srgb(0.33, 0.36, 0.42);
/// The report's colours: blue links in a green envelope, a yellow star.
const LINK_FILL: Color = Color::srgb(0.22, 0.42, 0.86);
const LINK_ENVELOPE: Color = Color::srgb(0.2, 0.78, 0.32);
const PIVOT: Color = Color::srgb(0.05, 0.07, 0.12);
const STAR: Color = Color::srgb(1.0, 0.86, 0.1);
const STAR_EDGE: Color = Color::srgb(0.55, 0.35, 0.0);

/// Width of the green envelope around a link, world units.
const ENVELOPE: f32 = 0.022;
/// Outer radius of the target star, world units.
const STAR_RADIUS: f32 = 0.16;

/// Which teaching overlays are drawn on the arm.
#[derive(Resource, Debug, Clone, Copy, PartialEq, Eq, Reflect)]
#[reflect(Resource)]
pub struct Overlays {
    /// Each joint's limit arc at its pivot; saturated joints ringed in orange.
    pub limits: bool,
    /// A faint ghost of the best pose of the run so far.
    pub ghost: bool,
    /// The manipulability ellipse at the tip.
    pub ellipse: bool,
}

impl Default for Overlays {
    fn default() -> Self {
        Self {
            limits: true,
            ghost: true,
            ellipse: true,
        }
    }
}

const LIMIT_ARC: Color = Color::srgba(0.45, 0.8, 0.95, 0.55);
const SATURATED: Color = Color::srgb(1.0, 0.55, 0.15);
const GHOST: Color = Color::srgba(0.9, 0.9, 1.0, 0.35);
const ELLIPSE: Color = Color::srgba(0.95, 0.5, 0.9, 0.8);
const GOAL: Color = Color::srgb(1.0, 0.95, 0.6);

/// The main chain's goals beside the target: an arrow on the star for the aim's angle, a
/// ring with a cross for a pole.
fn draw_goals(
    mut gizmos: Gizmos,
    chains: Query<(&IkChain, Option<&IkAim>, Option<&IkBend>), MainArm>,
) {
    for (chain, aim, bend) in &chains {
        if let (Some(IkAimDirection::Angle(angle)), IkTarget::Point(at)) =
            (aim.map(|a| a.direction), chain.target)
        {
            let tip = at + Vec2::from_angle(angle) * controls::AIM_HANDLE;
            gizmos.arrow_2d(at, tip, GOAL).with_tip_length(0.1);
        }
        if let Some(&IkBend::TowardPoint(pole)) = bend {
            gizmos.circle_2d(
                Isometry2d::from_translation(pole),
                controls::GRAB_RADIUS * 0.6,
                GOAL,
            );
            gizmos.cross_2d(Isometry2d::from_translation(pole), 0.06, GOAL);
        }
    }
}

const TOUR_PATH: Color = Color::srgba(1.0, 0.86, 0.1, 0.25);
const TRAIL: Color = Color::srgb(0.4, 0.95, 0.85);

/// The figure-eight tour: its path, faint, and the tip's trail, fading with age.
fn draw_tour(mut gizmos: Gizmos, tour: Res<FigureEight>, trail: Res<TipTrail>) {
    if !tour.on {
        return;
    }
    let steps = 96;
    gizmos.linestrip_2d(
        (0..=steps).map(|k| tour.point(std::f32::consts::TAU * k as f32 / steps as f32)),
        TOUR_PATH,
    );
    let n = trail.0.len().max(1) as f32;
    gizmos.linestrip_gradient_2d(
        trail
            .0
            .iter()
            .enumerate()
            .map(|(i, &p)| (p, TRAIL.with_alpha(0.1 + 0.9 * i as f32 / n))),
    );
}

/// Limit arcs, saturated joints, the best pose and the manipulability ellipse.
fn draw_overlays(
    mut gizmos: Gizmos,
    overlays: Res<Overlays>,
    arms: Query<&IkChainSolver, MainArm>,
    links: Query<(&GlobalTransform, &Transform, &IkJoint, &LinkShape)>,
    mut scratch: Local<(Vec<Point>, Vec<Point>)>,
) {
    for solver in &arms {
        if overlays.limits {
            for entity in solver.joints() {
                let Ok((global, local, joint, shape)) = links.get(*entity) else {
                    continue;
                };
                let pivot = global.translation().truncate();
                let world = global.rotation().to_euler(EulerRot::XYZ).2;
                let parent = world - local.rotation.to_euler(EulerRot::XYZ).2;
                let limits = joint.limits();
                let (lo, hi) = (limits.min as f32, limits.max as f32);
                let span = (hi - lo).min(std::f32::consts::TAU);

                let radius = (shape.width * 0.9).max(0.09);
                let angle = f64::from(joint.angle);
                let saturated =
                    (angle - limits.min).abs() < 1e-6 || (angle - limits.max).abs() < 1e-6;
                let colour = if saturated { SATURATED } else { LIMIT_ARC };
                // A gizmo arc starts at its rotated +y and sweeps counter-clockwise, as joint
                // angles count: it starts at the lower bound.
                gizmos
                    .arc_2d(
                        Isometry2d::new(pivot, Rot2::radians(parent + lo)),
                        span,
                        radius,
                        colour,
                    )
                    .resolution(48);
                if saturated {
                    gizmos.circle_2d(
                        Isometry2d::from_translation(pivot),
                        radius * 0.55,
                        SATURATED,
                    );
                }
            }
        }
        let run = solver.exact();
        let (chain, best) = (run.chain, run.best);
        let n = chain.len();
        let (pivots, columns) = &mut *scratch;
        pivots.resize(n, Point::ZERO);
        columns.resize(n, Point::ZERO);
        if overlays.ghost && best.len() == n {
            let tip = chain.pivots(best, pivots);
            let points = pivots
                .iter()
                .chain(std::iter::once(&tip))
                .map(|&p| solver.to_world(p.into()));
            gizmos.linestrip_2d(points, GHOST);
        }
        if overlays.ellipse {
            // The playground's arms are solved in the world's frame, so the ellipse's axes
            // are world directions.
            let tip = chain.jacobian(run.shown, pivots, columns);
            let (big, small, angle) = manipulability(columns);
            // Scaled so the report's arm shows an ellipse about its hand's size.
            let scale = 0.25 / chain.reach().max(1e-9);
            gizmos.ellipse_2d(
                Isometry2d::new(solver.to_world(tip.into()), Rot2::radians(angle as f32)),
                Vec2::new((big * scale) as f32, (small * scale).max(1e-3) as f32),
                ELLIPSE,
            );
        }
    }
}

/// Multisample count for the world camera: 1 (off), 2 or 4.
#[derive(Resource, Debug, Clone, Copy, PartialEq, Eq)]
pub struct Antialiasing(pub u32);

impl Default for Antialiasing {
    /// Off by default: under software rendering 4× MSAA about doubles the frame time.
    fn default() -> Self {
        Self(1)
    }
}

fn spawn_camera(mut commands: Commands, antialiasing: Res<Antialiasing>) {
    let msaa = match antialiasing.0 {
        2 => Msaa::Sample2,
        4 => Msaa::Sample4,
        _ => Msaa::Off,
    };
    commands.spawn((
        Name::new("Camera"),
        Camera2d,
        Projection::Orthographic(OrthographicProjection::default_2d()),
        msaa,
    ));
}

/// Keeps the whole canvas visible, centred in the part of the window the panel leaves free,
/// whatever the window's size: the same mapping as [`crate::input::cursor_to_world`].
fn fit_camera_to_canvas(
    window: Query<&Window, With<PrimaryWindow>>,
    layout: Res<UiLayout>,
    canvas: Res<Canvas>,
    camera: Single<(&mut Projection, &mut Transform), With<Camera2d>>,
) {
    let Ok(window) = window.single() else {
        return;
    };
    let size = window.size();
    let viewport = canvas_viewport(size, &layout);
    if viewport.width() < 1.0 || viewport.height() < 1.0 {
        // Minimized or tiny: keep the last good framing rather than divide by zero.
        return;
    }
    let canvas = canvas.0;
    let world_per_px = (canvas.width() / viewport.width()).max(canvas.height() / viewport.height());
    let window_centre = size / 2.0;
    let shift = viewport.center() - window_centre;
    let centre = canvas.center() - Vec2::new(shift.x, -shift.y) * world_per_px;
    let (mut projection, mut transform) = camera.into_inner();
    let (width, height) = (size.x * world_per_px, size.y * world_per_px);
    if let Projection::Orthographic(ortho) = &mut *projection {
        let unchanged = matches!(ortho.scaling_mode,
            ScalingMode::Fixed { width: w, height: h } if w == width && h == height);
        if !unchanged {
            ortho.scaling_mode = ScalingMode::Fixed { width, height };
        }
    }
    let at = centre.extend(transform.translation.z);
    if transform.translation != at {
        transform.translation = at;
    }
}

/// The filled square behind the arm; one, resized to each new canvas.
#[derive(Component, Debug, Clone, Copy, Default)]
struct CanvasFill;

/// Spawns the canvas fill (a unit square) once, and scales it over the canvas whenever the
/// canvas changes (a new arm file brings its own).
fn fill_canvas(
    canvas: Res<Canvas>,
    mut fill: Query<&mut Transform, With<CanvasFill>>,
    mut commands: Commands,
    mut meshes: ResMut<Assets<Mesh>>,
    mut materials: ResMut<Assets<ColorMaterial>>,
) {
    let c = canvas.0;
    let placed = Transform::from_translation(c.center().extend(-10.0)).with_scale(Vec3::new(
        c.width(),
        c.height(),
        1.0,
    ));
    match fill.single_mut() {
        Ok(mut transform) => {
            if canvas.is_changed() && *transform != placed {
                *transform = placed;
            }
        }
        Err(_) => {
            commands.spawn((
                Name::new("Canvas"),
                CanvasFill,
                Mesh2d(meshes.add(Rectangle::new(1.0, 1.0))),
                MeshMaterial2d(materials.add(CANVAS_FILL)),
                placed,
            ));
        }
    }
}

/// The grid and axes over the canvas.
fn draw_canvas(mut gizmos: Gizmos, canvas: Res<Canvas>) {
    let c = canvas.0;
    let (x0, x1) = (c.min.x.ceil() as i32, c.max.x.floor() as i32);
    for x in x0..=x1 {
        let colour = if x == 0 { AXES } else { GRID };
        gizmos.line_2d(
            Vec2::new(x as f32, c.min.y),
            Vec2::new(x as f32, c.max.y),
            colour,
        );
    }
    let (y0, y1) = (c.min.y.ceil() as i32, c.max.y.floor() as i32);
    for y in y0..=y1 {
        let colour = if y == 0 { AXES } else { GRID };
        gizmos.line_2d(
            Vec2::new(c.min.x, y as f32),
            Vec2::new(c.max.x, y as f32),
            colour,
        );
    }
}

/// Gives each new link its envelope, fill and pivot as child meshes.
fn dress_links(
    mut commands: Commands,
    links: Query<(Entity, &LinkShape), Added<LinkShape>>,
    mut meshes: ResMut<Assets<Mesh>>,
    mut materials: ResMut<Assets<ColorMaterial>>,
) {
    if links.is_empty() {
        return;
    }
    let solid = (
        materials.add(LINK_FILL),
        materials.add(LINK_ENVELOPE),
        materials.add(PIVOT),
    );
    // The comparison arm: the same colours, see-through.
    let mut see_through = |c: Color| {
        materials.add(ColorMaterial {
            color: c.with_alpha(0.35),
            alpha_mode: bevy::sprite_render::AlphaMode2d::Blend,
            ..default()
        })
    };
    let ghost = (
        see_through(LINK_FILL),
        see_through(LINK_ENVELOPE),
        see_through(PIVOT),
    );
    for (entity, shape) in &links {
        let (fill, envelope, pivot) = if shape.see_through { &ghost } else { &solid };
        let (w, l) = (shape.width, shape.length);
        commands.entity(entity).with_children(|parent| {
            parent.spawn((
                Mesh2d(meshes.add(fan_mesh(&link_outline(
                    w + 2.0 * ENVELOPE,
                    l + 2.0 * ENVELOPE,
                    -ENVELOPE,
                )))),
                MeshMaterial2d(envelope.clone()),
                Transform::default(),
            ));
            parent.spawn((
                Mesh2d(meshes.add(fan_mesh(&link_outline(w, l, 0.0)))),
                MeshMaterial2d(fill.clone()),
                Transform::from_xyz(0.0, 0.0, 0.002),
            ));
            parent.spawn((
                Mesh2d(meshes.add(Circle::new((w * 0.16).max(0.012)))),
                MeshMaterial2d(pivot.clone()),
                Transform::from_xyz(0.0, 0.0, 0.004),
            ));
        });
    }
}

/// Gives each new target marker its star.
fn dress_targets(
    mut commands: Commands,
    markers: Query<Entity, Added<TargetMarker>>,
    mut meshes: ResMut<Assets<Mesh>>,
    mut materials: ResMut<Assets<ColorMaterial>>,
) {
    for entity in &markers {
        let edge = fan_mesh(&star_outline(STAR_RADIUS * 1.25, STAR_RADIUS * 0.55));
        let star = fan_mesh(&star_outline(STAR_RADIUS, STAR_RADIUS * 0.42));
        commands.entity(entity).with_children(|parent| {
            parent.spawn((
                Mesh2d(meshes.add(edge)),
                MeshMaterial2d(materials.add(STAR_EDGE)),
                Transform::default(),
            ));
            parent.spawn((
                Mesh2d(meshes.add(star)),
                MeshMaterial2d(materials.add(STAR)),
                Transform::from_xyz(0.0, 0.0, 0.01),
            ));
        });
    }
}

/// A link's outline, counter-clockwise: `width` at the bottom, tapering to 85 % at the
/// top, corners chamfered, from `y0` to `y0 + length` along +y.
fn link_outline(width: f32, length: f32, y0: f32) -> Vec<Vec2> {
    let (hb, ht) = (width / 2.0, width * 0.85 / 2.0);
    let c = (width * 0.25).min(length * 0.25);
    let y1 = y0 + length;
    vec![
        Vec2::new(-hb + c, y0),
        Vec2::new(hb - c, y0),
        Vec2::new(hb, y0 + c),
        Vec2::new(ht, y1 - c),
        Vec2::new(ht - c, y1),
        Vec2::new(-ht + c, y1),
        Vec2::new(-ht, y1 - c),
        Vec2::new(-hb, y0 + c),
    ]
}

/// A five-pointed star's outline, counter-clockwise, one point up.
fn star_outline(outer: f32, inner: f32) -> Vec<Vec2> {
    (0..10)
        .map(|i| {
            let r = if i % 2 == 0 { outer } else { inner };
            let a = std::f32::consts::FRAC_PI_2 + i as f32 * std::f32::consts::PI / 5.0;
            Vec2::new(a.cos(), a.sin()) * r
        })
        .collect()
}

/// A triangle fan from the centroid over a star-shaped outline.
fn fan_mesh(outline: &[Vec2]) -> Mesh {
    let centre = outline.iter().copied().sum::<Vec2>() / outline.len() as f32;
    let mut positions = vec![[centre.x, centre.y, 0.0]];
    positions.extend(outline.iter().map(|p| [p.x, p.y, 0.0]));
    let n = outline.len() as u32;
    let indices: Vec<u32> = (0..n).flat_map(|i| [0, 1 + i, 1 + (i + 1) % n]).collect();
    let count = positions.len();
    Mesh::new(
        PrimitiveTopology::TriangleList,
        RenderAssetUsages::default(),
    )
    .with_inserted_attribute(Mesh::ATTRIBUTE_POSITION, positions)
    .with_inserted_attribute(Mesh::ATTRIBUTE_NORMAL, vec![[0.0, 0.0, 1.0]; count])
    .with_inserted_attribute(Mesh::ATTRIBUTE_UV_0, vec![[0.0, 0.0]; count])
    .with_inserted_indices(Indices::U32(indices))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A new arm file brings a new canvas: the fill follows it rather than staying where
    /// the first arm's canvas was.
    #[test]
    fn the_canvas_fill_follows_a_new_canvas() {
        let mut app = App::new();
        app.add_plugins(MinimalPlugins)
            .init_resource::<Assets<Mesh>>()
            .init_resource::<Assets<ColorMaterial>>()
            .insert_resource(Canvas(Rect::new(-3.0, -3.0, 4.0, 4.0)))
            .add_systems(Update, fill_canvas);
        app.update();
        app.update();
        let fill = |app: &mut App| {
            let mut q = app
                .world_mut()
                .query_filtered::<&Transform, With<CanvasFill>>();
            let all: Vec<Transform> = q.iter(app.world()).copied().collect();
            assert_eq!(all.len(), 1, "one canvas fill");
            all[0]
        };
        let first = fill(&mut app);
        assert_eq!(first.translation.truncate(), Vec2::new(0.5, 0.5));
        assert_eq!(first.scale.truncate(), Vec2::new(7.0, 7.0));
        app.insert_resource(Canvas(Rect::new(-10.0, -2.0, 10.0, 8.0)));
        app.update();
        let second = fill(&mut app);
        assert_eq!(second.translation.truncate(), Vec2::new(0.0, 3.0));
        assert_eq!(second.scale.truncate(), Vec2::new(20.0, 10.0));
    }
}
