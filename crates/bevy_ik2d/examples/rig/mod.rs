//! The figure the `body` and `character` examples share: one [`IkBody`] with a pelvis that
//! slides, a stiff spine of two joints, two arms holding a two-handed sword, and two legs;
//! each joint an entity with a sprite along its link. Each example adds what is its own
//! (the animation, the goals it moves, the panel).
//!
//! Lengths are pixels; a limb's joints rest straight along +y of their parent, the arms and
//! legs turned to hang down from the shoulders and hips.

use std::f32::consts::PI;

use bevy::prelude::*;
use bevy_ik2d::prelude::*;

pub const SKIN: Color = Color::srgb(0.93, 0.76, 0.62);
pub const SHIRT: Color = Color::srgb(0.25, 0.45, 0.8);
pub const TROUSERS: Color = Color::srgb(0.3, 0.3, 0.38);
pub const STEEL: Color = Color::srgb(0.85, 0.87, 0.92);
pub const SHOE: Color = Color::srgb(0.35, 0.22, 0.15);

/// The hips above the body's root, at rest.
pub const HIPS: f32 = 180.0;
/// The shoulders above the hips: the spine's two links.
pub const SHOULDERS: f32 = 120.0;
/// A foot, from the ankle to the toe (the feet's chains end at the toes).
pub const FOOT: f32 = 26.0;

/// The pelvis, which slides down 120 and up 10.
#[derive(Component)]
pub struct Pelvis;

/// A chain's name in the examples' panels.
#[derive(Component)]
pub struct Limb(pub &'static str);

/// The figure's entities an example adds to.
// The `body` example does not animate, so it reads no shoulder or elbow.
#[allow(dead_code)]
pub struct Rig {
    /// The main and the off arm's shoulders and elbows.
    pub shoulders: [Entity; 2],
    pub elbows: [Entity; 2],
    /// The main and the off hand's chains.
    pub hands: [Entity; 2],
    /// The back and the front foot's chains.
    pub feet: [Entity; 2],
}

/// Within a tenth of a pixel: the default (a thousandth) asks more of five goals at once
/// than a screen shows.
pub fn chain(target: IkTarget) -> IkChain {
    IkChain::new(target).with_settings(IkSettings {
        threshold: 0.1,
        ..IkSettings::default()
    })
}

/// A joint named `name` at `at` in `parent`'s frame, turned `rotation` at rest, with the
/// sprite along its link (+y, `length` long).
pub fn joint(
    commands: &mut Commands,
    (name, parent): (&str, Entity),
    (at, rotation): (Vec2, f32),
    joint: IkJoint,
    (length, colour): (f32, Color),
) -> Entity {
    commands
        .spawn((
            Name::new(name.to_owned()),
            joint,
            Transform::from_translation(at.extend(0.1))
                .with_rotation(Quat::from_rotation_z(rotation)),
            Visibility::default(),
            ChildOf(parent),
            children![(
                Sprite::from_color(colour, Vec2::new(22.0, length)),
                Transform::from_xyz(0.0, length / 2.0, 0.0),
            )],
        ))
        .id()
}

/// Spawns the figure on `body` (an entity with [`IkBody`]): joints named `main shoulder`,
/// `main elbow`, `main wrist`, `off …`, `back hip`, `back knee`, `back ankle`, `front …`, `lower spine`
/// and `upper spine`; the hands at levels 2 (main) and 3 (off, on the sword's grip), the
/// feet at level 0, with no target yet.
pub fn spawn_rig(commands: &mut Commands, body: Entity) -> Rig {
    // Hips that may drop 120, stiff: they lower only when asked or needed.
    let pelvis = commands
        .spawn((
            Name::new("pelvis"),
            Pelvis,
            IkSlider::new(Vec2::Y)
                .with_limits(-120.0, 10.0)
                .with_stiffness(2.0),
            Transform::from_xyz(0.0, HIPS, 0.0),
            Visibility::default(),
            ChildOf(body),
            children![(
                Sprite::from_color(TROUSERS, Vec2::new(70.0, 26.0)),
                Transform::default()
            )],
        ))
        .id();
    // A stiff spine of two joints: it leans only as far as the arms cannot reach alone.
    let stiff = IkJoint::new()
        .with_limits(-0.5, 0.5)
        .with_preferred(0.0, 1.0);
    let half = SHOULDERS / 2.0;
    let lower = joint(
        commands,
        ("lower spine", pelvis),
        (Vec2::ZERO, 0.0),
        stiff,
        (half, SHIRT),
    );
    let upper = joint(
        commands,
        ("upper spine", lower),
        (Vec2::new(0.0, half), 0.0),
        stiff,
        (half, SHIRT),
    );
    commands.spawn((
        Sprite::from_color(SKIN, Vec2::new(54.0, 60.0)),
        Transform::from_xyz(6.0, half + 35.0, 0.2),
        ChildOf(upper),
    ));
    // Two arms from the top of the spine: shoulder, elbow (bends one way), wrist.
    let mut shoulders = [Entity::PLACEHOLDER; 2];
    let mut elbows = [Entity::PLACEHOLDER; 2];
    let mut hands = [Entity::PLACEHOLDER; 2];
    let mut wrists = [Entity::PLACEHOLDER; 2];
    for (k, (name, limb, level)) in [("main", "main hand", 2), ("off", "off hand", 3)]
        .into_iter()
        .enumerate()
    {
        shoulders[k] = joint(
            commands,
            (&format!("{name} shoulder"), upper),
            (Vec2::new(0.0, half), PI),
            IkJoint::new().with_limits(-2.6, 2.6),
            (60.0, SHIRT),
        );
        elbows[k] = joint(
            commands,
            (&format!("{name} elbow"), shoulders[k]),
            (Vec2::new(0.0, 60.0), 0.0),
            IkJoint::new().with_limits(0.0, 2.6),
            (56.0, SKIN),
        );
        wrists[k] = joint(
            commands,
            (&format!("{name} wrist"), elbows[k]),
            (Vec2::new(0.0, 56.0), 0.0),
            IkJoint::new().with_limits(-0.8, 0.8),
            (20.0, SKIN),
        );
        hands[k] = commands
            .spawn((
                Name::new(limb),
                Limb(limb),
                chain(IkTarget::None),
                IkPriority::level(level),
                Transform::from_xyz(0.0, 20.0, 0.0),
                ChildOf(wrists[k]),
            ))
            .id();
    }
    // The sword, held across the main hand: the blade along the hand's +x, the handle
    // behind it, where the off hand takes it 22 below the main hand.
    let sword = commands
        .spawn((
            Transform::from_xyz(0.0, 20.0, 0.35),
            Visibility::default(),
            ChildOf(wrists[0]),
            children![
                (
                    Sprite::from_color(Color::srgb(0.45, 0.3, 0.2), Vec2::new(56.0, 10.0)),
                    Transform::from_xyz(-18.0, 0.0, 0.0),
                ),
                (
                    Sprite::from_color(STEEL, Vec2::new(200.0, 12.0)),
                    Transform::from_xyz(110.0, 0.0, 0.0),
                ),
            ],
        ))
        .id();
    let grip = commands
        .spawn((Transform::from_xyz(-22.0, 0.0, 0.0), ChildOf(sword)))
        .id();
    commands
        .entity(hands[1])
        .insert(chain(IkTarget::Entity(grip)));
    // Two legs from the pelvis: hip, knee (bends forward), ankle, and the foot forward of
    // it to the toe, the chain's end.
    let mut feet = [Entity::PLACEHOLDER; 2];
    for (k, (name, limb, x)) in [("back", "back foot", -24.0), ("front", "front foot", 24.0)]
        .into_iter()
        .enumerate()
    {
        let hip = joint(
            commands,
            (&format!("{name} hip"), pelvis),
            (Vec2::new(x, 0.0), PI),
            IkJoint::new().with_limits(-1.4, 1.4),
            (90.0, TROUSERS),
        );
        let knee = joint(
            commands,
            (&format!("{name} knee"), hip),
            (Vec2::new(0.0, 90.0), 0.0),
            IkJoint::new().with_limits(-2.4, 0.0),
            (90.0, TROUSERS),
        );
        // The foot turned forward, a quarter turn from the shin, as it rests: a shoe along
        // it, its sole on the line from the ankle to the toe.
        let ankle = commands
            .spawn((
                Name::new(format!("{name} ankle")),
                IkJoint::new().with_limits(-0.9, 0.9),
                Transform::from_xyz(0.0, 90.0, 0.1).with_rotation(Quat::from_rotation_z(PI / 2.0)),
                Visibility::default(),
                ChildOf(knee),
                children![(
                    Sprite::from_color(SHOE, Vec2::new(12.0, FOOT + 8.0)),
                    Transform::from_xyz(-6.0, FOOT / 2.0 - 4.0, 0.0),
                )],
            ))
            .id();
        feet[k] = commands
            .spawn((
                Name::new(limb),
                Limb(limb),
                chain(IkTarget::None),
                IkPriority::level(0),
                Transform::from_xyz(0.0, FOOT, 0.0),
                ChildOf(ankle),
            ))
            .id();
    }
    Rig {
        shoulders,
        elbows,
        hands,
        feet,
    }
}
