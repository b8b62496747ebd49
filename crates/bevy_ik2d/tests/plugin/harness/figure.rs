//! The bodies' figure, which the bodies' tests and the body bench's plugin rows share: a
//! root ([`IkBody`]) with a pelvis 90 up that slides (−60 to +5, stiffness 2), two spine
//! joints (±0.5 rad, stiffness 1), two arms (shoulder ±2.6, elbow 0 to 2.6, wrist ±0.8;
//! links 30, 30, 28 and a hand of 10) hanging from the top of the spine, and two legs (hip
//! ±1.4, knee −2.4 to 0; 45 and 45) from the pelvis at x = ∓12, spawned as games spawn one:
//! every limb straight. Its chains have no target; hands at level 1, feet at level 0.

use std::f32::consts::PI;

use bevy::prelude::*;
use bevy_ik2d::prelude::*;

/// The chains' threshold, world units.
pub const FIGURE_THRESHOLD: f32 = 0.01;

/// The figure's entities.
pub struct Figure {
    pub root: Entity,
    pub pelvis: Entity,
    pub joints: Vec<Entity>,
    pub hands: [Entity; 2],
    pub feet: [Entity; 2],
    /// The hands' and feet's chain entities' parents (the wrists and knees).
    pub wrists: [Entity; 2],
}

/// A joint's limits and stiffness, as spawned.
pub fn joint(min: f32, max: f32, stiffness: f32) -> IkJoint {
    IkJoint::new()
        .with_limits(min, max)
        .with_preferred(0.0, stiffness)
}

/// Spawns the figure at `at` (scale `scale` on the root), its limbs in `order` (a
/// permutation of 0..4: left arm, right arm, left leg, right leg).
pub fn spawn_figure(world: &mut World, at: Vec2, scale: Vec3, order: [usize; 4]) -> Figure {
    let root = world
        .spawn((
            Transform::from_translation(at.extend(0.0)).with_scale(scale),
            IkBody::default(),
        ))
        .id();
    spawn_figure_on(world, root, order)
}

/// The figure's joints and chains below `root` (which may not be an [`IkBody`] yet).
pub fn spawn_figure_on(world: &mut World, root: Entity, order: [usize; 4]) -> Figure {
    let settings = IkSettings {
        threshold: FIGURE_THRESHOLD,
        ..IkSettings::default()
    };
    let pelvis = world
        .spawn((
            Transform::from_xyz(0.0, 90.0, 0.0),
            IkSlider::new(Vec2::Y)
                .with_limits(-60.0, 5.0)
                .with_stiffness(2.0),
            ChildOf(root),
        ))
        .id();
    let lower = world
        .spawn((Transform::default(), joint(-0.5, 0.5, 1.0), ChildOf(pelvis)))
        .id();
    let upper = world
        .spawn((
            Transform::from_xyz(0.0, 30.0, 0.0),
            joint(-0.5, 0.5, 1.0),
            ChildOf(lower),
        ))
        .id();
    let mut joints = vec![pelvis, lower, upper];
    let mut hands = [Entity::PLACEHOLDER; 2];
    let mut wrists = [Entity::PLACEHOLDER; 2];
    let mut feet = [Entity::PLACEHOLDER; 2];
    for limb in order {
        if limb < 2 {
            let shoulder = world
                .spawn((
                    Transform::from_xyz(0.0, 30.0, 0.0).with_rotation(Quat::from_rotation_z(PI)),
                    joint(-2.6, 2.6, 0.0),
                    ChildOf(upper),
                ))
                .id();
            let elbow = world
                .spawn((
                    Transform::from_xyz(0.0, 30.0, 0.0),
                    joint(0.0, 2.6, 0.0),
                    ChildOf(shoulder),
                ))
                .id();
            let wrist = world
                .spawn((
                    Transform::from_xyz(0.0, 28.0, 0.0),
                    joint(-0.8, 0.8, 0.0),
                    ChildOf(elbow),
                ))
                .id();
            let hand = world
                .spawn((
                    Transform::from_xyz(0.0, 10.0, 0.0),
                    IkChain::new(IkTarget::None).with_settings(settings),
                    IkPriority::level(1),
                    ChildOf(wrist),
                ))
                .id();
            joints.extend([shoulder, elbow, wrist]);
            hands[limb] = hand;
            wrists[limb] = wrist;
        } else {
            let x = if limb == 2 { -12.0 } else { 12.0 };
            let hip = world
                .spawn((
                    Transform::from_xyz(x, 0.0, 0.0).with_rotation(Quat::from_rotation_z(PI)),
                    joint(-1.4, 1.4, 0.0),
                    ChildOf(pelvis),
                ))
                .id();
            let knee = world
                .spawn((
                    Transform::from_xyz(0.0, 45.0, 0.0),
                    joint(-2.4, 0.0, 0.0),
                    ChildOf(hip),
                ))
                .id();
            let foot = world
                .spawn((
                    Transform::from_xyz(0.0, 45.0, 0.0),
                    IkChain::new(IkTarget::None).with_settings(settings),
                    IkPriority::level(0),
                    ChildOf(knee),
                ))
                .id();
            joints.extend([hip, knee]);
            feet[limb - 2] = foot;
        }
    }
    Figure {
        root,
        pelvis,
        joints,
        hands,
        feet,
        wrists,
    }
}
