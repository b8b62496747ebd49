//! Thousands of chains, each reaching for its own circling target, with a frame-time
//! readout: how the plugin scales. The count is the first argument (default 2,000). G turns
//! the IK's debug gizmos on and off (every chain drawn: slow with many).
//!
//! `cargo run --release --example many_chains -- 5000`

use std::collections::VecDeque;

use arm_ik::prelude::*;
use bevy::prelude::*;
use bevy_egui::{EguiContexts, EguiPlugin, EguiPrimaryContextPass, egui};

fn main() {
    let count = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(2_000usize);
    App::new()
        .add_plugins((
            DefaultPlugins,
            EguiPlugin::default(),
            IkPlugin::default(),
            IkGizmosPlugin,
        ))
        .insert_gizmo_config(
            IkGizmos::default(),
            GizmoConfig {
                enabled: false,
                ..default()
            },
        )
        .insert_resource(ChainCount(count))
        .add_systems(Startup, spawn_chains)
        .add_systems(Update, (move_targets, toggle_gizmos))
        .add_systems(EguiPrimaryContextPass, readout)
        .run();
}

#[derive(Resource)]
struct ChainCount(usize);

/// Where a chain's target circles, world units, and its phase, radians.
#[derive(Component)]
struct Orbit {
    centre: Vec2,
    phase: f32,
}

const SPACING: f32 = 24.0;
const LINKS: [f32; 4] = [8.0, 7.0, 5.0, 3.0];

fn spawn_chains(mut commands: Commands, count: Res<ChainCount>) {
    commands.spawn((
        Camera2d,
        Projection::Orthographic(OrthographicProjection {
            scale: (count.0 as f32).sqrt() * SPACING / 700.0,
            ..OrthographicProjection::default_2d()
        }),
    ));
    let side = (count.0 as f32).sqrt().ceil() as usize;
    for k in 0..count.0 {
        let base = (Vec2::new((k % side) as f32, (k / side) as f32) - side as f32 / 2.0) * SPACING;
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
            if let Some(parent) = parent {
                link.insert(ChildOf(parent));
            }
            parent = Some(link.id());
            at = Vec3::new(0.0, length, 0.0);
        }
        if let Some(end) = parent {
            commands.entity(end).insert((
                IkChain::to_point(base).with_offset(at.truncate()),
                Orbit {
                    centre: base,
                    phase: k as f32 * 0.37,
                },
            ));
        }
    }
}

fn toggle_gizmos(keys: Res<ButtonInput<KeyCode>>, mut store: ResMut<GizmoConfigStore>) {
    if keys.just_pressed(KeyCode::KeyG) {
        let (config, _) = store.config_mut::<IkGizmos>();
        config.enabled = !config.enabled;
    }
}

fn move_targets(time: Res<Time>, mut chains: Query<(&mut IkChain, &Orbit)>) {
    let t = time.elapsed_secs();
    chains.par_iter_mut().for_each(|(mut chain, orbit)| {
        let angle = orbit.phase + 0.8 * t;
        chain.target = IkTarget::Point(orbit.centre + Vec2::new(angle.cos(), angle.sin()) * 14.0);
    });
}

/// The median and worst frame time of the last 120 frames, and how the chains are doing.
fn readout(
    mut contexts: EguiContexts,
    time: Res<Time>,
    mut frames: Local<VecDeque<f32>>,
    statuses: Query<&IkStatus>,
) -> Result {
    frames.push_back(time.delta_secs() * 1000.0);
    if frames.len() > 120 {
        frames.pop_front();
    }
    let mut sorted: Vec<f32> = frames.iter().copied().collect();
    sorted.sort_by(f32::total_cmp);
    let median = sorted[sorted.len() / 2];
    let worst = sorted[sorted.len() - 1];
    let reached = statuses
        .iter()
        .filter(|s| s.state == IkState::Reached)
        .count();
    egui::Window::new("many chains").show(contexts.ctx_mut()?, |ui| {
        ui.label(format!(
            "{} chains, {reached} at their targets",
            statuses.iter().len()
        ));
        ui.label(format!(
            "frame time (last 120): median {median:.1} ms, worst {worst:.1} ms"
        ));
    });
    Ok(())
}
