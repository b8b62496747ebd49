//! Input: a left click (or a drag) on the canvas becomes a [`Retarget`] message; keys pause,
//! step, reset, toggle the limits, the figure-eight tour, the debug gizmos and the help
//! overlay.
//!
//! Runs in `RunFixedMainLoop` before the fixed loop, so `FixedUpdate` sees each click
//! exactly once whether a frame runs zero, one or several fixed steps.

use bevy::prelude::*;
use bevy::window::PrimaryWindow;

use crate::controls::{self, Action};
use crate::scene::{Canvas, FigureEight, MainArm, ResetPose, Retarget, SceneSystems, target_point};
use bevy_ik2d::plugin::{IkAim, IkAimDirection, IkBend, IkChain, IkControl, IkGizmos, IkTarget};

pub(super) fn plugin(app: &mut App) {
    app.init_resource::<UiLayout>()
        .configure_sets(
            RunFixedMainLoop,
            SceneSystems::Input.in_set(RunFixedMainLoopSystems::BeforeFixedMainLoop),
        )
        .add_systems(
            RunFixedMainLoop,
            (click_to_retarget, keyboard_controls).in_set(SceneSystems::Input),
        );
}

/// What the UI covers of the window, written by the UI each frame.
#[derive(Resource, Debug, Clone, Copy, Default, PartialEq, Reflect)]
#[reflect(Resource)]
pub struct UiLayout {
    /// Width of the inspector panel on the right edge, logical pixels.
    pub right_panel: f32,
    /// Height of any banner across the top edge, logical pixels.
    pub top_banner: f32,
    /// Whether the pointer is over an egui area (a click there is the UI's).
    pub pointer_over_ui: bool,
    /// Whether a text field has the keyboard (keys then are the UI's).
    pub keyboard_taken: bool,
    /// Whether the help overlay is shown (F1).
    pub help: bool,
}

/// The part of a window of logical size `window` left for the canvas, logical pixels
/// (origin top-left, y down). Never negative in size.
pub fn canvas_viewport(window: Vec2, layout: &UiLayout) -> Rect {
    let right = (window.x - layout.right_panel.max(0.0)).max(0.0);
    let top = layout.top_banner.clamp(0.0, window.y.max(0.0));
    Rect::new(0.0, top, right, window.y.max(top))
}

/// The world point under `cursor` (logical pixels, y down) when `canvas` is shown whole and
/// centred in `viewport`, letterboxed as Bevy's `ScalingMode::AutoMin` does. `None` when the
/// cursor is outside the viewport; a point outside the canvas square is clamped onto it.
pub fn cursor_to_world(cursor: Vec2, viewport: Rect, canvas: Rect) -> Option<Vec2> {
    if viewport.width() <= 0.0 || viewport.height() <= 0.0 || !viewport.contains(cursor) {
        return None;
    }
    let world_per_px = (canvas.width() / viewport.width()).max(canvas.height() / viewport.height());
    let offset = cursor - viewport.center();
    let world = canvas.center() + Vec2::new(offset.x, -offset.y) * world_per_px;
    world
        .is_finite()
        .then(|| world.clamp(canvas.min, canvas.max))
}

/// The window pixel (logical, y down) showing world point `world`: the inverse of
/// [`cursor_to_world`] inside the canvas.
pub fn world_to_cursor(world: Vec2, viewport: Rect, canvas: Rect) -> Vec2 {
    let px_per_world = (viewport.width() / canvas.width()).min(viewport.height() / canvas.height());
    let offset = (world - canvas.center()) * px_per_world;
    viewport.center() + Vec2::new(offset.x, -offset.y)
}

/// A press on the canvas retargets; holding the button and moving drags the target (follow
/// mode), each move starting a new run from the current pose.
/// What a press on the canvas took hold of.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
enum Grab {
    /// The target, to where the pointer is.
    #[default]
    Target,
    /// The tip of the aim's arrow on the star: the aim turns towards the pointer.
    Aim,
    /// The pole's ring: the pole moves with the pointer.
    Pole,
}

/// What a press at `at` takes hold of on `chain`: a handle within [`controls::GRAB_RADIUS`]
/// of it, else the target.
fn grab_at(at: Vec2, (chain, aim, bend): (&IkChain, Option<&IkAim>, Option<&IkBend>)) -> Grab {
    let near = |p: Vec2| p.distance(at) <= controls::GRAB_RADIUS;
    if let (Some(IkAimDirection::Angle(angle)), IkTarget::Point(star)) =
        (aim.map(|a| a.direction), chain.target)
        && near(star + Vec2::from_angle(angle) * controls::AIM_HANDLE)
    {
        return Grab::Aim;
    }
    if let Some(&IkBend::TowardPoint(pole)) = bend
        && near(pole)
    {
        return Grab::Pole;
    }
    Grab::Target
}

#[allow(
    clippy::too_many_arguments,
    reason = "a system: each parameter is one thing it reads or writes"
)]
fn click_to_retarget(
    buttons: Option<Res<ButtonInput<MouseButton>>>,
    window: Query<&Window, With<PrimaryWindow>>,
    layout: Res<UiLayout>,
    canvas: Option<Res<Canvas>>,
    mut main: Query<(&IkChain, Option<&mut IkAim>, Option<&mut IkBend>), MainArm>,
    mut dragging: Local<Option<Vec2>>,
    mut grab: Local<Grab>,
    mut retarget: MessageWriter<Retarget>,
) {
    let (Some(buttons), Some(canvas)) = (buttons, canvas) else {
        return;
    };
    // A scripted click may press and release within one frame: just_pressed still counts.
    let pressed_now = buttons.just_pressed(MouseButton::Left);
    if !pressed_now && !buttons.pressed(MouseButton::Left) {
        *dragging = None;
        return;
    }
    // A press that began on the UI stays the UI's until released.
    if pressed_now && layout.pointer_over_ui || !pressed_now && dragging.is_none() {
        return;
    }
    let Ok(window) = window.single() else {
        return;
    };
    // A minimized window reports no cursor; a cursor outside the window, none either.
    let Some(cursor) = window.cursor_position() else {
        return;
    };
    let viewport = canvas_viewport(window.size(), &layout);
    let Some(target) = cursor_to_world(cursor, viewport, canvas.0) else {
        return;
    };
    if pressed_now {
        *grab = main
            .single()
            .map_or(Grab::Target, |chain| grab_at(target, chain));
    }
    if pressed_now || *dragging != Some(target) {
        *dragging = Some(target);
        match (*grab, main.single_mut()) {
            (Grab::Aim, Ok((chain, Some(mut aim), _))) => {
                if let IkTarget::Point(star) = chain.target
                    && target != star
                {
                    aim.direction = IkAimDirection::Angle((target - star).to_angle());
                }
            }
            (Grab::Pole, Ok((_, _, Some(mut bend)))) => *bend = IkBend::TowardPoint(target),
            _ => {
                retarget.write(Retarget { target });
            }
        }
    }
    if !buttons.pressed(MouseButton::Left) {
        *dragging = None;
    }
}

/// The keys of [`controls::KEYS`] that act on the scene: pause, step, reset the pose,
/// limits on or off, the help overlay.
#[allow(
    clippy::too_many_arguments,
    reason = "a system: each parameter is one thing it reads or writes"
)]
fn keyboard_controls(
    keys: Option<Res<ButtonInput<KeyCode>>>,
    mut layout: ResMut<UiLayout>,
    mut control: ResMut<IkControl>,
    mut main: Query<&mut IkChain, MainArm>,
    mut reset: MessageWriter<ResetPose>,
    mut tour: ResMut<FigureEight>,
    gizmos: Option<ResMut<GizmoConfigStore>>,
) {
    let Some(keys) = keys else {
        return;
    };
    if layout.keyboard_taken {
        return;
    }
    let pressed = |action| controls::just_pressed(&keys, action);
    if pressed(Action::Pause) {
        control.paused = !control.paused;
    }
    if pressed(Action::Step) {
        control.paused = true;
        control.steps += 1;
    }
    if pressed(Action::ResetPose) {
        reset.write(ResetPose);
    }
    if pressed(Action::ToggleLimits) {
        // The comparison arm follows the main arm's settings; a change of settings starts
        // a new run, with every joint clamped when the limits come on.
        for mut chain in &mut main {
            chain.settings.constraints = !chain.settings.constraints;
        }
    }
    if pressed(Action::FigureEight) {
        let star = main.iter().next().and_then(target_point);
        tour.toggle(star);
    }
    if pressed(Action::DebugGizmos)
        && let Some(mut store) = gizmos
    {
        let (config, _) = store.config_mut::<IkGizmos>();
        config.enabled = !config.enabled;
    }
    if pressed(Action::Help) {
        layout.help = !layout.help;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const CANVAS: Rect = Rect {
        min: Vec2::new(-3.0, -3.0),
        max: Vec2::new(4.0, 4.0),
    };

    #[test]
    fn centre_of_viewport_is_centre_of_canvas() {
        let viewport = Rect::new(0.0, 0.0, 980.0, 800.0);
        let w = cursor_to_world(viewport.center(), viewport, CANVAS).unwrap();
        assert!(w.distance(Vec2::new(0.5, 0.5)) < 1e-5, "{w}");
    }

    #[test]
    fn letterboxed_corners_map_to_canvas_corners() {
        // Wider than tall: the square fills the height, centred horizontally.
        let viewport = Rect::new(0.0, 0.0, 1000.0, 700.0);
        let top_left = cursor_to_world(Vec2::new(150.0, 0.0), viewport, CANVAS).unwrap();
        assert!(top_left.distance(Vec2::new(-3.0, 4.0)) < 1e-4, "{top_left}");
        let bottom_right = cursor_to_world(Vec2::new(850.0, 700.0), viewport, CANVAS).unwrap();
        assert!(
            bottom_right.distance(Vec2::new(4.0, -3.0)) < 1e-4,
            "{bottom_right}"
        );
    }

    #[test]
    fn world_to_cursor_inverts_cursor_to_world() {
        let viewport = Rect::new(0.0, 40.0, 970.0, 800.0);
        for world in [
            Vec2::new(-1.0, 1.5),
            Vec2::new(3.9, -2.9),
            Vec2::new(0.5, 0.5),
        ] {
            let px = world_to_cursor(world, viewport, CANVAS);
            let back = cursor_to_world(px, viewport, CANVAS).unwrap();
            assert!(back.distance(world) < 1e-4, "{world} -> {px} -> {back}");
        }
    }

    #[test]
    fn outside_the_square_is_clamped_and_outside_the_viewport_is_none() {
        let viewport = Rect::new(0.0, 0.0, 1000.0, 700.0);
        let left = cursor_to_world(Vec2::new(10.0, 350.0), viewport, CANVAS).unwrap();
        assert_eq!(left.x, -3.0);
        assert!(cursor_to_world(Vec2::new(1001.0, 350.0), viewport, CANVAS).is_none());
        assert!(cursor_to_world(Vec2::ZERO, Rect::new(0.0, 0.0, 0.0, 0.0), CANVAS).is_none());
    }
}
