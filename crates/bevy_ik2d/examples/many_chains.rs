//! Thousands of chains, each reaching for its own target, with the IK's own time a tick
//! shown apart from the frame's: how the plugin scales, and what chains at rest cost.
//!
//! Keys: **Up** / **Down** double or halve the number of chains (or the panel's buttons),
//! **Space** stops the targets (the chains come to rest and sleep) or sets them circling
//! again, **G** the IK's debug gizmos (every chain drawn: slow with many). The panel plots
//! the last 120 frames' times beside the IK's own in them, and `IkDiagnosticsPlugin`'s
//! stages (where that time goes: reading the chains, starting runs, iterating, following
//! under the speed limits, writing the joints), CPU time over every thread. Its lanes
//! buttons choose where the runs go ([`IkLanes`]): SIMD lanes off, always on, or (the
//! plugin's default) chosen for a shape with at least 4,096 runs starting at once, which
//! this crowd reaches at 8,000 chains; the panel counts the chains whose runs are in lanes.
//! The first argument is the starting count (default 2,000).
//!
//! `cargo run --release --example many_chains -- 5000`

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use bevy::diagnostic::DiagnosticsStore;
use bevy::prelude::*;
use bevy_egui::{EguiContexts, EguiPlugin, EguiPrimaryContextPass, egui};
use bevy_ik2d::plugin::IkSystems;
use bevy_ik2d::prelude::*;
use egui_plot::{Legend, Line, Plot, PlotPoints};

fn main() {
    let count = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(2_000usize);
    App::new()
        .add_plugins((
            // No files to load, so no file watcher (the workspace builds Bevy with one, for
            // the playground's hot reload).
            DefaultPlugins.set(AssetPlugin {
                watch_for_changes_override: Some(false),
                ..default()
            }),
            EguiPlugin::default(),
            IkPlugin::default(),
            IkDiagnosticsPlugin,
            IkGizmosPlugin,
        ))
        .insert_gizmo_config(
            IkGizmos::default(),
            GizmoConfig {
                enabled: false,
                ..default()
            },
        )
        .insert_resource(Crowd {
            wanted: count,
            circling: true,
        })
        .init_resource::<IkClock>()
        .add_systems(Startup, spawn_camera)
        .add_systems(Update, (keys, resize_crowd, fit_camera).chain())
        .add_systems(
            FixedUpdate,
            (
                move_targets.before(IkSystems::Prepare),
                clock_start.before(IkSystems::Prepare).after(move_targets),
                clock_stop.after(IkSystems::Solve),
                count_tick,
            ),
        )
        .add_systems(
            PostUpdate,
            (
                clock_start.before(IkSystems::Frame),
                clock_stop
                    .after(IkSystems::Display)
                    .before(TransformSystems::Propagate),
            ),
        )
        .add_systems(Last, clock_frame)
        .add_systems(EguiPrimaryContextPass, readout)
        .run();
}

/// How many chains there are to be, and whether their targets circle or stand still.
#[derive(Resource)]
struct Crowd {
    wanted: usize,
    circling: bool,
}

/// A chain's root joint: its place in the crowd.
#[derive(Component)]
struct Seat(usize);

/// Where a chain's target circles, world units, and its phase, radians.
#[derive(Component)]
struct Orbit {
    centre: Vec2,
    phase: f32,
}

/// The wall-clock time the plugin's systems took: summed over the spans of this frame (the
/// fixed ticks' Prepare and Solve, and the frame's Frame and Display), with the last 120
/// frames' sums, and how many fixed ticks each of those frames ran. A span is wall time: on a machine
/// whose cores are busy (software rendering, say) it includes the systems' waits for a
/// free thread.
#[derive(Resource, Default)]
struct IkClock {
    started: Option<Instant>,
    this_frame: Duration,
    ticks_this_frame: u32,
    frames: VecDeque<f32>,
    ticks: VecDeque<f32>,
}

fn count_tick(mut clock: ResMut<IkClock>) {
    clock.ticks_this_frame += 1;
}

fn clock_start(mut clock: ResMut<IkClock>) {
    clock.started = Some(Instant::now());
}

fn clock_stop(mut clock: ResMut<IkClock>) {
    if let Some(t0) = clock.started.take() {
        clock.this_frame += t0.elapsed();
    }
}

fn clock_frame(mut clock: ResMut<IkClock>) {
    let ms = std::mem::take(&mut clock.this_frame).as_secs_f32() * 1e3;
    let ticks = std::mem::take(&mut clock.ticks_this_frame) as f32;
    clock.frames.push_back(ms);
    clock.ticks.push_back(ticks);
    if clock.frames.len() > 120 {
        clock.frames.pop_front();
        clock.ticks.pop_front();
    }
}

const SPACING: f32 = 24.0;
const LINKS: [f32; 4] = [8.0, 7.0, 5.0, 3.0];

fn spawn_camera(mut commands: Commands) {
    commands.spawn(Camera2d);
}

/// The side of the square a crowd of `count` fills.
fn side(count: usize) -> usize {
    (count.max(1) as f32).sqrt().ceil() as usize
}

/// Chain `k`'s place: the chains fill squares shell by shell (the k-th square of side s + 1
/// adds a column and a row to the one of side s), so that any count fills a square from
/// the corner and a chain keeps its place as the crowd grows or shrinks.
fn base_of(k: usize) -> Vec2 {
    let shell = (k as f64).sqrt() as usize;
    let along = k - shell * shell;
    let (x, y) = if along <= shell {
        (shell, along)
    } else {
        (along - shell - 1, shell)
    };
    Vec2::new(x as f32, y as f32) * SPACING
}

/// Where chain `k`'s target circles from: a point of its orbit.
fn orbit_point(centre: Vec2, angle: f32) -> Vec2 {
    centre + Vec2::new(angle.cos(), angle.sin()) * 14.0
}

fn spawn_chain(commands: &mut Commands, k: usize) {
    let base = base_of(k);
    let phase = k as f32 * 0.37;
    let mut parent: Option<Entity> = None;
    let mut at = base.extend(0.0);
    for (i, &length) in LINKS.iter().enumerate() {
        let mut link = commands.spawn((
            IkJoint::new().with_limits_deg(-120.0, 120.0),
            Transform::from_translation(at),
            Visibility::default(),
            children![(
                Sprite::from_color(
                    Color::hsl(200.0 + 40.0 * i as f32, 0.7, 0.6),
                    Vec2::new(2.0, length)
                ),
                Transform::from_xyz(0.0, length / 2.0, 0.0),
            )],
        ));
        match parent {
            Some(parent) => {
                link.insert(ChildOf(parent));
            }
            None => {
                link.insert(Seat(k));
            }
        }
        parent = Some(link.id());
        at = Vec3::new(0.0, length, 0.0);
    }
    if let Some(end) = parent {
        commands.entity(end).insert((
            IkChain::to_point(orbit_point(base, phase)).with_offset(at.truncate()),
            Orbit {
                centre: base,
                phase,
            },
        ));
    }
}

fn keys(
    keys: Res<ButtonInput<KeyCode>>,
    mut crowd: ResMut<Crowd>,
    mut store: ResMut<GizmoConfigStore>,
) {
    if keys.just_pressed(KeyCode::ArrowUp) {
        crowd.wanted = (crowd.wanted * 2).clamp(1, 200_000);
    }
    if keys.just_pressed(KeyCode::ArrowDown) {
        crowd.wanted = (crowd.wanted / 2).max(1);
    }
    if keys.just_pressed(KeyCode::Space) {
        crowd.circling = !crowd.circling;
    }
    if keys.just_pressed(KeyCode::KeyG) {
        let (config, _) = store.config_mut::<IkGizmos>();
        config.enabled = !config.enabled;
    }
}

/// Spawns or despawns chains until there are as many as wanted; a chain spawned joins the
/// grid of the new count (those already there keep their places).
fn resize_crowd(
    mut commands: Commands,
    crowd: Res<Crowd>,
    seats: Query<(Entity, &Seat)>,
    mut spawned: Local<usize>,
) {
    if !crowd.is_changed() && *spawned == crowd.wanted {
        return;
    }
    let have = seats.iter().len();
    if have < crowd.wanted {
        let mut taken = vec![false; crowd.wanted];
        for (_, seat) in &seats {
            if let Some(t) = taken.get_mut(seat.0) {
                *t = true;
            }
        }
        for k in (0..crowd.wanted).filter(|&k| !taken[k]) {
            spawn_chain(&mut commands, k);
        }
    } else {
        for (entity, seat) in &seats {
            if seat.0 >= crowd.wanted {
                // Its joints, sprites and chain go with it.
                commands.entity(entity).despawn();
            }
        }
    }
    *spawned = crowd.wanted;
}

fn fit_camera(
    crowd: Res<Crowd>,
    camera: Single<(&mut Projection, &mut Transform), With<Camera2d>>,
) {
    if crowd.is_changed() {
        let side = side(crowd.wanted) as f32;
        let (mut projection, mut transform) = camera.into_inner();
        *projection = Projection::Orthographic(OrthographicProjection {
            scale: (side + 1.0) * SPACING / 650.0,
            ..OrthographicProjection::default_2d()
        });
        // The square's centre, a little right of it so that the panel does not cover it.
        let centre = (side - 1.0) / 2.0 * SPACING;
        transform.translation = Vec3::new(centre - 0.2 * side * SPACING, centre, 0.0);
    }
}

fn move_targets(time: Res<Time>, crowd: Res<Crowd>, mut chains: Query<(&mut IkChain, &Orbit)>) {
    if !crowd.circling {
        // Targets left where they are: the chains come to rest and sleep.
        return;
    }
    let t = time.elapsed_secs();
    chains.par_iter_mut().for_each(|(mut chain, orbit)| {
        chain.target = IkTarget::Point(orbit_point(orbit.centre, orbit.phase + 0.8 * t));
    });
}

/// The median and worst of the last 120 frames' times, and of the IK's own time in them.
fn readout(
    mut contexts: EguiContexts,
    time: Res<Time>,
    clock: Res<IkClock>,
    (mut crowd, mut lanes): (ResMut<Crowd>, ResMut<IkLanes>),
    mut frames: Local<VecDeque<f32>>,
    statuses: Query<(&IkStatus, &IkChainSolver)>,
    diagnostics: Res<DiagnosticsStore>,
) -> Result {
    frames.push_back(time.delta_secs() * 1000.0);
    if frames.len() > 120 {
        frames.pop_front();
    }
    let (frame_median, frame_worst) = median_and_worst(frames.iter().copied());
    let (ik_median, ik_worst) = median_and_worst(clock.frames.iter().copied());
    let (ticks_median, _) = median_and_worst(clock.ticks.iter().copied());
    let (mut reached, mut moving, mut in_lanes) = (0, 0, 0);
    for (s, solver) in &statuses {
        reached += usize::from(s.state == IkState::Reached);
        moving += usize::from(s.state == IkState::Moving);
        in_lanes += usize::from(solver.in_lanes());
    }
    let chains = statuses.iter().len();
    egui::Window::new("many chains").show(contexts.ctx_mut()?, |ui| {
        ui.horizontal(|ui| {
            ui.label(format!("{chains} chains"));
            if ui.button("÷2").clicked() {
                crowd.wanted = (crowd.wanted / 2).max(1);
            }
            if ui.button("×2").clicked() {
                crowd.wanted = (crowd.wanted * 2).min(200_000);
            }
            let label = if crowd.circling {
                "stop targets"
            } else {
                "circle targets"
            };
            if ui.button(label).clicked() {
                crowd.circling = !crowd.circling;
            }
        });
        ui.label(format!("{reached} at their targets, {moving} moving"));
        ui.horizontal(|ui| {
            ui.label("SIMD lanes:");
            let mode = &mut lanes.mode;
            ui.selectable_value(mode, IkLaneMode::Off, "off");
            ui.selectable_value(mode, IkLaneMode::Auto, "auto");
            ui.selectable_value(mode, IkLaneMode::On, "on");
            ui.label(format!("{in_lanes} chains' runs in lanes"));
        });
        ui.label(format!(
            "IK: median {ik_median:.2} ms a frame, worst {ik_worst:.2} ms"
        ));
        ui.label(format!(
            "  its systems alone, in {ticks_median:.0} fixed ticks a frame"
        ));
        ui.label("  (wall time: waits for busy cores count)");
        if chains > 0 {
            ui.label(format!(
                "  = {:.0} ns a chain",
                f64::from(ik_median) * 1e6 / chains as f64
            ));
        }
        ui.label(format!(
            "frame: median {frame_median:.1} ms, worst {frame_worst:.1} ms (last 120)"
        ));
        times_plot(ui, &frames, &clock.frames);
        ui.collapsing(
            "where the IK's time goes (CPU ms a tick or a frame, all threads)",
            |ui| {
                for path in IkDiagnosticsPlugin::paths() {
                    if let Some(ms) = diagnostics.get(&path).and_then(|d| d.smoothed()) {
                        ui.label(format!("{path}: {ms:.3} ms"));
                    }
                }
            },
        );
        ui.weak("Up / Down: ×2 / ÷2 chains · Space: stop or circle the targets · G: gizmos");
    });
    Ok(())
}

/// The last 120 frames' times and the IK's own in them, milliseconds.
fn times_plot(ui: &mut egui::Ui, frames: &VecDeque<f32>, ik: &VecDeque<f32>) {
    let series = |times: &VecDeque<f32>| -> PlotPoints<'static> {
        times
            .iter()
            .enumerate()
            .map(|(i, &ms)| [i as f64, f64::from(ms)])
            .collect()
    };
    Plot::new("times")
        .height(120.0)
        .legend(Legend::default())
        .allow_drag(false)
        .allow_zoom(false)
        .allow_scroll(false)
        .include_y(0.0)
        .x_axis_label("frame (last 120)")
        .y_axis_label("ms")
        .show(ui, |plot| {
            plot.line(Line::new("frame", series(frames)));
            plot.line(Line::new("IK", series(ik)));
        });
}

fn median_and_worst(values: impl Iterator<Item = f32>) -> (f32, f32) {
    let mut sorted: Vec<f32> = values.collect();
    if sorted.is_empty() {
        return (0.0, 0.0);
    }
    sorted.sort_by(f32::total_cmp);
    (sorted[sorted.len() / 2], sorted[sorted.len() - 1])
}
