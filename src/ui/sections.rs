//! The inspector panel's sections: status, comparison, convergence plot, joints, goals,
//! motion, solver settings, controls.

use bevy::prelude::*;
use bevy_egui::egui;

use crate::arm_file::{angle_to_file, limits_from_file, limits_to_file};
use crate::controls;
use crate::scene::{
    CompareSettings, Comparison, FigureEight, MAX_ITERATIONS_PER_TICK, RunHistory,
    SCENE_ITERATIONS_PER_TICK, report_settings, scene_settings, target_point,
};
use bevy_ik2d::plugin::{
    IkAim, IkAimDirection, IkBend, IkChain, IkChainSolver, IkJoint, IkPosture, IkSettings,
    IkSoftReach, IkSpeedLimit, IkState, IkStatus, IkWeight,
};
use bevy_ik2d::solver::{Method, SolverSettings};

/// Every method with its two lines, as the help shows them.
pub(super) fn method_help() -> String {
    Method::ALL
        .iter()
        .map(|m| {
            let [what, limits] = m.summary();
            format!("{}: {what}\n    {limits}", m.name())
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// The comparison arm: on or off, its method, and how it is doing.
pub(super) fn compare_section(
    ui: &mut egui::Ui,
    compare: &mut CompareSettings,
    arm: Option<(&IkStatus, &Comparison)>,
) {
    ui.horizontal(|ui| {
        ui.checkbox(&mut compare.enabled, "compare with")
            .on_hover_text("a see-through second arm solving the same targets from the same start with another method");
        egui::ComboBox::from_id_salt("compare_method")
            .selected_text(compare.method.name())
            .show_ui(ui, |ui| {
                for m in Method::ITERATIVE {
                    ui.selectable_value(&mut compare.method, m, m.name());
                }
            });
    });
    if let Some((status, comparison)) = arm {
        ui.label(format!(
            "{}: {} · distance {:.5} · best {:.5} · {} iterations",
            comparison.method.name(),
            status.state,
            status.distance,
            status.best_distance,
            status.iterations
        ));
    }
}

/// Distance against iteration, log scale, with the threshold; the previous run faint.
pub(super) fn convergence_plot(ui: &mut egui::Ui, history: &RunHistory, threshold: f64) {
    use egui_plot::{HLine, Line, Plot, PlotPoints};
    let log = |d: f64| d.max(1e-12).log10();
    let points = |run: &[(u32, f64)]| -> PlotPoints<'static> {
        run.iter().map(|&(i, d)| [f64::from(i), log(d)]).collect()
    };
    Plot::new("convergence")
        .height(130.0)
        .allow_drag(false)
        .allow_zoom(false)
        .allow_scroll(false)
        .include_y(log(threshold.max(1e-6)) - 0.5)
        .include_y(0.0)
        .x_axis_label("iteration")
        .y_axis_formatter(|mark, _| format!("1e{:.0}", mark.value))
        .show(ui, |plot| {
            plot.line(
                Line::new("previous run", points(&history.previous))
                    .color(egui::Color32::from_rgba_unmultiplied(150, 150, 160, 90)),
            );
            plot.line(
                Line::new("distance", points(&history.current))
                    .color(egui::Color32::from_rgb(250, 210, 80)),
            );
            if threshold > 0.0 {
                plot.hline(
                    HLine::new("threshold", log(threshold))
                        .color(egui::Color32::from_rgb(110, 220, 120)),
                );
            }
        });
}

/// The status as one coloured line: moving (paused, searching, held to the speed limit),
/// reached, short of the goal and why, or what is wrong.
fn status_line(solver: &IkChainSolver, status: &IkStatus, paused: bool) -> (String, egui::Color32) {
    let (moving, reached, short) = (
        egui::Color32::from_rgb(250, 210, 80),
        egui::Color32::from_rgb(110, 220, 120),
        egui::Color32::from_rgb(250, 150, 70),
    );
    match status.state {
        IkState::Moving if paused => (
            "⏸ paused (space resumes)".to_owned(),
            egui::Color32::from_rgb(150, 190, 250),
        ),
        IkState::Moving if solver.searching() => {
            ("▶ searching at full steps for a way out".to_owned(), moving)
        }
        IkState::Moving if status.speed_limited => {
            ("▶ moving, held to the speed limit".to_owned(), moving)
        }
        IkState::Moving | IkState::Idle => (format!("▶ {}", status.state), moving),
        IkState::Reached => (format!("✔ {}", status.state), reached),
        IkState::BestEffort { reason, .. } => {
            (format!("⚠ {} ({})", status.state, reason.why()), short)
        }
        IkState::Invalid(cause) => (format!("⚠ {cause}"), short),
    }
}

pub(super) fn status_section(
    ui: &mut egui::Ui,
    chain: &IkChain,
    solver: &IkChainSolver,
    status: &IkStatus,
    cursor: Option<Vec2>,
    paused: bool,
) {
    let settings = &chain.settings;
    let target = target_point(chain).unwrap_or(Vec2::NAN);
    let (text, colour) = status_line(solver, status, paused);
    ui.strong("Status");
    ui.colored_label(colour, text);
    let tip = solver.tip_world();
    egui::Grid::new("status").num_columns(2).show(ui, |ui| {
        ui.label("iterations");
        ui.label(format!(
            "{} / {}",
            status.iterations, settings.max_iterations
        ));
        ui.end_row();
        ui.label("distance");
        ui.label(format!("{:.5}", status.distance));
        ui.end_row();
        ui.label("best distance");
        ui.label(format!("{:.5}", status.best_distance));
        ui.end_row();
        if let Some(angle_error) = status.angle_error {
            ui.label("angle error");
            let given_up = match status.state.given_up() {
                Some(goal) => format!(" (gave up the {})", format!("{goal:?}").to_lowercase()),
                None => String::new(),
            };
            ui.label(format!("{:.2}°{given_up}", angle_error.to_degrees()));
            ui.end_row();
        }
        ui.label("damping in use");
        ui.label(format!("λ = {:.4}", solver.damping_used()));
        ui.end_row();
        ui.label("restarts");
        ui.label(format!("{} / {}", status.restarts, settings.restarts));
        ui.end_row();
        ui.label("threshold");
        ui.label(format!("{:.5}", settings.threshold));
        ui.end_row();
        ui.label("target");
        ui.label(format!("({:.3}, {:.3})", target.x, target.y));
        ui.end_row();
        ui.label("tip");
        ui.label(format!("({:.3}, {:.3})", tip.x, tip.y));
        ui.end_row();
        ui.label("cursor");
        ui.label(match cursor {
            Some(c) => format!("({:.3}, {:.3})", c.x, c.y),
            None => "—".to_owned(),
        });
        ui.end_row();
        ui.label("links");
        ui.label(format!("{}", solver.joints().len()));
        ui.end_row();
    });
}

/// Per-joint angle and limits in degrees; an edit reaches the plugin, which starts a new
/// run from there.
pub(super) fn joints_section(
    ui: &mut egui::Ui,
    solver: &IkChainSolver,
    joints: &mut Query<(&Name, &mut IkJoint)>,
    constraints: bool,
) {
    // The arm file's convention, so that the numbers here are the ones a saved file holds.
    ui.strong("Joints (degrees, clockwise positive, as in arm files)");
    egui::Grid::new("joints")
        .num_columns(5)
        .striped(true)
        .show(ui, |ui| {
            ui.label("joint");
            ui.label("angle");
            ui.label("min");
            ui.label("max");
            ui.label("stiff")
                .on_hover_text("how strongly the posture (Goals) holds the joint at rest: 0 not at all, 1 the usual");
            ui.end_row();
            for entity in solver.joints() {
                let Ok((name, mut joint)) = joints.get_mut(*entity) else {
                    continue;
                };
                ui.label(name.as_str());
                ui.label(degrees_label(f64::from(joint.angle)));
                let (mut min, mut max) = limits_to_file(joint.limits());
                let min_edit = ui.add(
                    egui::DragValue::new(&mut min)
                        .range(-360.0..=360.0)
                        .speed(0.5)
                        .fixed_decimals(1),
                );
                let max_edit = ui.add(
                    egui::DragValue::new(&mut max)
                        .range(-360.0..=360.0)
                        .speed(0.5)
                        .fixed_decimals(1),
                );
                let mut stiffness = joint.stiffness;
                if ui
                    .add(
                        egui::DragValue::new(&mut stiffness)
                            .range(0.0..=10.0)
                            .speed(0.05)
                            .max_decimals(2),
                    )
                    .changed()
                {
                    joint.stiffness = stiffness;
                }
                ui.end_row();
                if min_edit.changed() || max_edit.changed() {
                    // Keep min <= max by moving the other bound along.
                    if min_edit.changed() && min > max {
                        max = min;
                    }
                    if max_edit.changed() && max < min {
                        min = max;
                    }
                    let limits = limits_from_file(min, max);
                    joint.min = limits.min as f32;
                    joint.max = limits.max as f32;
                    if constraints {
                        joint.angle = joint.limits().clamp(f64::from(joint.angle)) as f32;
                    }
                }
            }
        });
}

/// The main chain's solver settings and iterations per tick, and the display's interpolation;
/// a changed setting starts a new run (the plugin sees it). Returns whether to reset the
/// pose.
pub(super) fn solver_section(
    ui: &mut egui::Ui,
    chain: &mut Mut<IkChain>,
    interpolate: &mut bool,
) -> bool {
    let mut reset = false;
    // Edited on a copy and written back only when changed, so that an untouched panel
    // leaves the chain unchanged.
    let mut settings = SolverSettings::from(&chain.settings);
    let mut per_tick = chain.iterations_per_tick;
    ui.strong("Solver");
    solver_grid(ui, &mut settings, &mut per_tick);
    ui.checkbox(&mut settings.constraints, "joint limits (constraints)");
    ui.checkbox(interpolate, "interpolate between ticks");
    ui.horizontal(|ui| {
        if ui
            .button("Reset pose")
            .on_hover_text("back to the straight rest pose, then solve again")
            .clicked()
        {
            reset = true;
        }
        if ui
            .button("Report's method")
            .on_hover_text("λ = 0, 1/100 steps, clamping, no stall detection: the report exactly")
            .clicked()
        {
            settings = report_settings(&settings);
        }
        if ui.button("Defaults").clicked() {
            settings = scene_settings(Method::default());
            per_tick = SCENE_ITERATIONS_PER_TICK;
        }
    });
    let settings = IkSettings::from(&settings);
    if settings != chain.settings {
        chain.settings = settings;
    }
    if per_tick != chain.iterations_per_tick {
        chain.iterations_per_tick = per_tick;
    }
    reset
}

/// The solver's settings, one row each, and the iterations a tick.
fn solver_grid(ui: &mut egui::Ui, settings: &mut SolverSettings, per_tick: &mut u32) {
    egui::Grid::new("solver").num_columns(2).show(ui, |ui| {
        ui.label("method").on_hover_text(method_help());
        egui::ComboBox::from_id_salt("method")
            .selected_text(settings.method.name())
            .show_ui(ui, |ui| {
                for m in Method::ITERATIVE {
                    ui.selectable_value(&mut settings.method, m, m.name());
                }
            });
        ui.end_row();
        ui.label("damping λ").on_hover_text(
            "report: the constant λ, world units (0 is the report's undamped pseudo-inverse)\n\
             dls, limit-aware: the largest λ, as a share of the reach, reached at singular poses\n\
             ccd, fabrik, transpose, sdls: not used (sdls damps each direction on its own)",
        );
        ui.add(
            egui::DragValue::new(&mut settings.damping)
                .range(0.0..=10.0)
                .speed(0.002)
                .max_decimals(4),
        );
        ui.end_row();
        ui.label("step fraction")
            .on_hover_text("share of the remaining error asked of each iteration (report: 0.01)");
        ui.add(egui::Slider::new(&mut settings.step_fraction, 0.001..=1.0).logarithmic(true));
        ui.end_row();
        ui.label("threshold").on_hover_text("distance that counts as reached, world units");
        ui.add(
            egui::DragValue::new(&mut settings.threshold)
                .range(0.0..=1.0)
                .speed(0.0001)
                .max_decimals(5),
        );
        ui.end_row();
        ui.label("iteration cap");
        ui.add(egui::DragValue::new(&mut settings.max_iterations).range(0..=10_000_000));
        ui.end_row();
        ui.label("stall window")
            .on_hover_text("a run that gains less than a tenth of a healthy run's progress over this many iterations (10⁻⁶ at full steps) ends best effort; 0 never");
        ui.add(egui::DragValue::new(&mut settings.stall_window).range(0..=1_000_000));
        ui.end_row();
        ui.label("restarts")
            .on_hover_text("limit-aware: tries from other poses after a stall short of a target within reach");
        ui.add(egui::DragValue::new(&mut settings.restarts).range(0..=1000));
        ui.end_row();
        ui.label("iterations / tick").on_hover_text("64 fixed ticks a second");
        ui.add(
            egui::Slider::new(per_tick, 1..=MAX_ITERATIONS_PER_TICK)
                .logarithmic(true),
        );
        ui.end_row();
    });
}

/// A chain's goal components as the inspector edits them, each `None` absent: edited on
/// a copy, and only what changed is written back ([`GoalEdit::apply`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct GoalEdit {
    pub(super) aim: Option<IkAim>,
    pub(super) bend: Option<IkBend>,
    pub(super) posture: Option<IkPosture>,
    pub(super) speed: Option<IkSpeedLimit>,
    pub(super) soft: Option<IkSoftReach>,
    pub(super) weight: Option<IkWeight>,
}

/// The query item [`GoalEdit`] is read from.
pub(super) type GoalComponents<'a> = (
    Option<&'a IkAim>,
    Option<&'a IkBend>,
    Option<&'a IkPosture>,
    Option<&'a IkSpeedLimit>,
    Option<&'a IkSoftReach>,
    Option<&'a IkWeight>,
);

impl GoalEdit {
    pub(super) fn of((aim, bend, posture, speed, soft, weight): GoalComponents) -> Self {
        Self {
            aim: aim.copied(),
            bend: bend.copied(),
            posture: posture.copied(),
            speed: speed.copied(),
            soft: soft.copied(),
            weight: weight.copied(),
        }
    }

    /// Inserts on `entity` each goal that differs from `before`, and removes each gone.
    pub(super) fn apply(self, before: Self, entity: &mut EntityCommands) {
        fn put<T: Component + PartialEq>(now: Option<T>, was: Option<T>, e: &mut EntityCommands) {
            if now != was {
                match now {
                    Some(goal) => {
                        e.insert(goal);
                    }
                    None => {
                        e.remove::<T>();
                    }
                }
            }
        }
        put(self.aim, before.aim, entity);
        put(self.bend, before.bend, entity);
        put(self.posture, before.posture, entity);
        put(self.speed, before.speed, entity);
        put(self.soft, before.soft, entity);
        put(self.weight, before.weight, entity);
    }
}

/// The goals beside the position: the way the hand points (an angle with its weight and
/// threshold), the side the arm bends to (a sign or a pole), and the posture's pull.
pub(super) fn goals_section(ui: &mut egui::Ui, goals: &mut GoalEdit) {
    ui.strong("Goals");
    let was = goals.aim;
    let (mut weight, mut threshold) =
        was.map_or((1.0, IkAim::DEFAULT_THRESHOLD), |a| (a.weight, a.threshold));
    let threshold_deg = threshold.to_degrees();
    let mut threshold_shown = threshold_deg;
    let mut bend = goals.bend;
    let mut posture = goals.posture.map_or(0.0, |p| p.weight);
    let mut pointing = was.is_some();
    let mut direction = was.map(|a| a.direction);
    egui::Grid::new("goals").num_columns(2).show(ui, |ui| {
        ui.checkbox(&mut pointing, "point the hand")
            .on_hover_text("the last link (wrist to fingertip) points at this world angle, degrees counter-clockwise from +x, as Bevy's Rot2 counts; the position comes first");
        let mut degrees = match direction {
            Some(IkAimDirection::Angle(a)) => a.to_degrees(),
            _ => 90.0,
        };
        let edited = ui
            .add_enabled(
                pointing,
                egui::DragValue::new(&mut degrees)
                    .range(-360.0..=360.0)
                    .speed(1.0)
                    .suffix("°"),
            )
            .changed();
        if pointing && (edited || direction.is_none()) {
            direction = Some(IkAimDirection::Angle(degrees.to_radians()));
        }
        ui.end_row();
        ui.label("aim weight, threshold")
            .on_hover_text("the share of the angle error each iteration asks for; the angle that counts as met");
        ui.horizontal(|ui| {
            ui.add(egui::DragValue::new(&mut weight).range(0.0..=1.0).speed(0.01));
            ui.add(
                egui::DragValue::new(&mut threshold_shown)
                    .range(0.0..=45.0)
                    .speed(0.05)
                    .max_decimals(2)
                    .suffix("°"),
            );
        });
        ui.end_row();
        bend_rows(ui, &mut bend);
        ui.label("posture").on_hover_text(
            "the pull, 0 to 1, towards the rest pose once the target is met, in the joints the goals leave free (0: no posture); each joint's stiffness (in Joints) says how strongly it is held",
        );
        ui.add(egui::Slider::new(&mut posture, 0.0..=1.0));
        ui.end_row();
    });
    // The threshold is shown in degrees: written back only when the degrees changed, so
    // that the round trip does not edit it.
    if threshold_shown != threshold_deg {
        threshold = threshold_shown.to_radians();
    }
    goals.aim = match (pointing, direction) {
        (true, Some(direction)) => Some(IkAim {
            direction,
            weight,
            threshold,
        }),
        _ => None,
    };
    goals.bend = bend;
    goals.posture = (posture > 0.0).then_some(IkPosture::new(posture));
}

/// The goals grid's bend rows: the side, and a pole's point where it bends towards one.
fn bend_rows(ui: &mut egui::Ui, bend: &mut Option<IkBend>) {
    ui.label("bend").on_hover_text(
        "the side of the line from the root to the target the elbow takes: the sign of its angle, or towards a pole (drawn as a ring); a two-joint chain is solved exactly that way; a longer one starts from its pose mirrored across the root–target line when its middle joint lies on the other side, and pulls it over once the target is met",
    );
    let name = match *bend {
        None => "free",
        Some(IkBend::CounterClockwise) => "counter-clockwise",
        Some(IkBend::Clockwise) => "clockwise",
        Some(IkBend::TowardPoint(_) | IkBend::TowardEntity(_)) => "towards a pole",
    };
    egui::ComboBox::from_id_salt("bend")
        .selected_text(name)
        .show_ui(ui, |ui| {
            ui.selectable_value(bend, None, "free");
            ui.selectable_value(bend, Some(IkBend::CounterClockwise), "counter-clockwise");
            ui.selectable_value(bend, Some(IkBend::Clockwise), "clockwise");
            let pole = match *bend {
                Some(IkBend::TowardPoint(p)) => p,
                _ => Vec2::new(2.5, 0.5),
            };
            ui.selectable_value(bend, Some(IkBend::TowardPoint(pole)), "towards a pole");
        });
    ui.end_row();
    if let Some(IkBend::TowardPoint(mut pole)) = *bend {
        ui.label("pole x, y");
        ui.horizontal(|ui| {
            ui.add(
                egui::DragValue::new(&mut pole.x)
                    .range(-10.0..=10.0)
                    .speed(0.02),
            );
            ui.add(
                egui::DragValue::new(&mut pole.y)
                    .range(-10.0..=10.0)
                    .speed(0.02),
            );
        });
        *bend = Some(IkBend::TowardPoint(pole));
        ui.end_row();
    }
}

/// How the arm moves: its speed limit, soft reach and weight, and the figure-eight tour.
pub(super) fn motion_section(
    ui: &mut egui::Ui,
    chain: &IkChain,
    goals: &mut GoalEdit,
    tour: &mut FigureEight,
) {
    ui.strong("Motion");
    let mut limited = goals.speed.is_some();
    let mut speed = goals.speed.unwrap_or_default().0;
    let mut soft = goals.soft.map_or(0.0, |s| s.0);
    let mut weight = goals.weight.map_or(1.0, |w| w.0);
    egui::Grid::new("motion").num_columns(2).show(ui, |ui| {
        ui.checkbox(&mut limited, "speed limit").on_hover_text(
            "no joint turns faster than this, radians a second of the solver's clock, so the arm moves the same at any tick rate; the shown pose follows the solver's, every joint arriving at once; off: as fast as the solver goes",
        );
        ui.add_enabled(
            limited,
            egui::DragValue::new(&mut speed)
                .range(0.0..=100.0)
                .speed(0.05)
                .suffix(" rad/s"),
        );
        ui.end_row();
        ui.label("soft reach").on_hover_text(
            "as the target nears the full reach, the hand eases in over this distance instead of snapping straight (0: off)",
        );
        ui.add(egui::DragValue::new(&mut soft).range(0.0..=2.0).speed(0.01));
        ui.end_row();
        ui.label("IK weight").on_hover_text(
            "the share of the IK's pose shown over the arm's own (in a game, its animation; here the rest pose): 1 the IK alone, 0 none; the IK keeps solving underneath",
        );
        ui.add(egui::Slider::new(&mut weight, 0.0..=1.0));
        ui.end_row();
        let star = target_point(chain);
        let mut touring = tour.on;
        if ui
            .checkbox(&mut touring, "figure-eight (E)")
            .on_hover_text("the star tours a figure-eight around where it is, the tip's trail drawn: watch the method track a moving target")
            .changed()
        {
            tour.toggle(star);
        }
        ui.horizontal(|ui| {
            ui.add(
                egui::DragValue::new(&mut tour.half_width)
                    .range(0.05..=3.0)
                    .speed(0.01)
                    .prefix("½ width "),
            );
            ui.add(
                egui::DragValue::new(&mut tour.period)
                    .range(0.5..=30.0)
                    .speed(0.05)
                    .suffix(" s a loop"),
            );
        });
        ui.end_row();
    });
    goals.speed = limited.then_some(IkSpeedLimit(speed));
    goals.soft = (soft > 0.0).then_some(IkSoftReach(soft));
    goals.weight = (weight < 1.0).then_some(IkWeight(weight));
}

/// The keys and the mouse, from [`controls`].
pub(super) fn controls_section(ui: &mut egui::Ui) {
    ui.strong("Controls");
    // Wrapped rows, not a grid: a grid's cells do not wrap, and its width would widen the
    // panel (whose width the canvas's framing takes).
    for (key, what) in controls::input_rows() {
        ui.horizontal_wrapped(|ui| {
            ui.strong(key);
            ui.label(what);
        });
    }
}

/// A joint angle (radians, counter-clockwise) as the inspector shows it: in the arm file's
/// degrees to one decimal, never "-0.0" (a joint resting a hair's breadth from 0 at its
/// limit reads 0.0).
pub(super) fn degrees_label(radians: f64) -> String {
    let tenths = (angle_to_file(radians) * 10.0).round();
    // Adding 0.0 turns −0.0 into +0.0.
    format!("{:7.1}", tenths / 10.0 + 0.0)
}

#[cfg(test)]
mod tests {
    use super::degrees_label;

    #[test]
    fn angles_read_in_degrees_without_a_negative_zero() {
        assert_eq!(degrees_label(-1e-9).trim(), "0.0");
        assert_eq!(degrees_label(-0.0).trim(), "0.0");
        // Counter-clockwise radians read as the file's clockwise degrees.
        assert_eq!(degrees_label(std::f64::consts::FRAC_PI_2).trim(), "-90.0");
        assert_eq!(degrees_label(0.8_f64.to_radians()).trim(), "-0.8");
    }
}
