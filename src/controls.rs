//! Every control of the playground in one table: the keys (which input and automation
//! read), the mouse and the inspector's sections. The F1 overlay lists them all, the
//! inspector's Controls section the keys and the mouse, and the README's table has exactly
//! these rows (a test holds it to them).

use bevy::prelude::*;

/// What a key does.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Action {
    /// Pause or resume every chain.
    Pause,
    /// One iteration, paused.
    Step,
    /// The pose back to rest, solving again.
    ResetPose,
    /// Joint limits on or off.
    ToggleLimits,
    /// The star touring a figure-eight, the tip's trail drawn.
    FigureEight,
    /// The IK's debug gizmos (`IkGizmosPlugin`) on or off.
    DebugGizmos,
    /// The help overlay.
    Help,
    /// Bevy's world inspector.
    WorldInspector,
    /// A screenshot (with `--screenshot PATH`).
    Screenshot,
    /// Quit.
    Quit,
}

/// A key of the playground: the key, with Ctrl or not, and how the help names it.
#[derive(Clone, Copy, Debug)]
pub struct KeyControl {
    /// What it does.
    pub action: Action,
    /// The key.
    pub key: KeyCode,
    /// Whether Ctrl must be held.
    pub ctrl: bool,
    /// The key as people read it.
    pub label: &'static str,
    /// What it does, in words.
    pub what: &'static str,
}

/// The keys.
pub const KEYS: [KeyControl; 10] = [
    key(
        Action::Pause,
        KeyCode::Space,
        "space",
        "pause / resume the solver",
    ),
    key(Action::Step, KeyCode::Period, ".", "one iteration (pauses)"),
    key(
        Action::ResetPose,
        KeyCode::KeyR,
        "R",
        "reset the pose to rest and solve again",
    ),
    key(
        Action::ToggleLimits,
        KeyCode::KeyC,
        "C",
        "joint limits on / off",
    ),
    key(
        Action::FigureEight,
        KeyCode::KeyE,
        "E",
        "the star tours a figure-eight around where it is (the tip's trail drawn); again: it stops",
    ),
    key(
        Action::DebugGizmos,
        KeyCode::KeyG,
        "G",
        "the IK's debug gizmos on / off: bones coloured by status, limit arcs, target, pole, reach",
    ),
    key(Action::Help, KeyCode::F1, "F1", "this list of controls"),
    key(
        Action::WorldInspector,
        KeyCode::F2,
        "F2",
        "world inspector: the raw components (IkJoint, IkChain, IkStatus, …), in radians",
    ),
    key(
        Action::Screenshot,
        KeyCode::F12,
        "F12",
        "screenshot (with --screenshot PATH)",
    ),
    KeyControl {
        action: Action::Quit,
        key: KeyCode::KeyQ,
        ctrl: true,
        label: "Ctrl+Q",
        what: "quit",
    },
];

const fn key(action: Action, key: KeyCode, label: &'static str, what: &'static str) -> KeyControl {
    KeyControl {
        action,
        key,
        ctrl: false,
        label,
        what,
    }
}

/// The mouse: what it does, and what.
pub const MOUSE: [(&str, &str); 3] = [
    (
        "left click",
        "move the target there (beside the square: onto its edge; on the panel: nothing); a new run starts from the current pose",
    ),
    (
        "left drag",
        "follow mode: the target follows the pointer, each move a new run from the current pose",
    ),
    (
        "left drag on a handle",
        "the arrow's tip on the star turns the hand's aim; the pole's ring moves the pole (Goals)",
    ),
];

/// How far the aim's arrow reaches from the star, world units: its tip is the handle that
/// turns the aim.
pub const AIM_HANDLE: f32 = 0.45;

/// How near a press must be to a handle (the aim's arrow tip, the pole) to take it, world
/// units.
pub const GRAB_RADIUS: f32 = 0.15;

/// The inspector's sections: their names, and what they hold.
pub const INSPECTOR: [(&str, &str); 8] = [
    (
        "Joints",
        "each joint's angle and limits in degrees, clockwise positive as arm files count them, and its stiffness for the posture; a limit moved past the angle clamps it and the arm solves again",
    ),
    (
        "Goals",
        "point the hand at a world angle (degrees counter-clockwise from +x, drawn as an arrow on the star) with its weight and threshold; the elbow's bend: free, a sign, or towards a pole (a ring); the posture's pull towards the rest pose",
    ),
    (
        "Motion",
        "the speed limit (radians a second, or none), the soft reach (world units), the IK's weight over the arm's own pose, the figure-eight tour's size and loop time",
    ),
    (
        "Solver",
        "method, damping, step fraction, threshold, iteration cap, stall window, restarts, iterations per tick, limits, interpolation; Reset pose, Report's method, Defaults",
    ),
    (
        "show",
        "limit arcs (orange: joint at its limit), the run's best pose, the manipulability ellipse, the reachability map",
    ),
    (
        "compare with",
        "a see-through second arm solving each target from the same start with another method (any of the seven)",
    ),
    (
        "race every method",
        "a window plotting every method's distance against iteration for each new run: same start, same target, each at its own preset",
    ),
    (
        "Arm files",
        "a preset or any path: Load, Save (limits, target and solver settings with the arm); the file in use reloads when saved, if it is in the arm folder",
    ),
];

/// The mouse and the keys, as (control, what it does) rows.
pub fn input_rows() -> impl Iterator<Item = (&'static str, &'static str)> {
    MOUSE
        .into_iter()
        .chain(KEYS.iter().map(|k| (k.label, k.what)))
}

/// The key that does `action`.
pub fn key_of(action: Action) -> KeyCode {
    control(action).key
}

fn control(action: Action) -> &'static KeyControl {
    KEYS.iter()
        .find(|k| k.action == action)
        .expect("every action has a key")
}

/// Whether `action`'s key went down this frame (with Ctrl held where it needs it; a
/// scripted Ctrl+Q may press and release Ctrl within the same frame).
pub fn just_pressed(keys: &ButtonInput<KeyCode>, action: Action) -> bool {
    let k = control(action);
    let ctrl = [KeyCode::ControlLeft, KeyCode::ControlRight];
    keys.just_pressed(k.key) && (!k.ctrl || keys.any_pressed(ctrl) || keys.any_just_released(ctrl))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The README's table of controls is this one: the same rows, in the same order.
    #[test]
    fn the_readme_lists_exactly_the_controls() {
        let readme = include_str!("../README.md");
        let start = readme
            .find("| control | what it does |")
            .expect("the README has a table of controls");
        let rows: Vec<&str> = readme[start..]
            .lines()
            .skip(2)
            .take_while(|l| l.starts_with('|'))
            .collect();
        let expected: Vec<String> = input_rows()
            .map(|(key, what)| format!("| {key} | {what} |"))
            .chain(
                INSPECTOR
                    .iter()
                    .map(|(section, what)| format!("| inspector → {section} | {what} |")),
            )
            .collect();
        assert_eq!(rows, expected);
    }

    #[test]
    fn ctrl_q_needs_ctrl_and_plain_keys_do_not() {
        let mut keys = ButtonInput::<KeyCode>::default();
        keys.press(KeyCode::KeyQ);
        assert!(!just_pressed(&keys, Action::Quit));
        keys.press(KeyCode::ControlLeft);
        assert!(just_pressed(&keys, Action::Quit));
        keys.press(KeyCode::Space);
        assert!(just_pressed(&keys, Action::Pause));
        assert!(!just_pressed(&keys, Action::Step));
        let actions: Vec<Action> = KEYS.iter().map(|k| k.action).collect();
        for (i, a) in actions.iter().enumerate() {
            assert!(!actions[i + 1..].contains(a), "{a:?} has two keys");
        }
    }
}
