//! The egui inspector: run status, solver settings, per-joint limits, and an optional
//! world inspector (F2). Systems run in `EguiPrimaryContextPass`.

use bevy::input::common_conditions::input_toggle_active;
use bevy::prelude::*;
use bevy::window::PrimaryWindow;
use bevy_egui::{EguiContexts, EguiPlugin, EguiPrimaryContextPass, egui};
use bevy_inspector_egui::quick::WorldInspectorPlugin;

use bevy::ecs::system::SystemParam;

use crate::arm_file::PRESETS;
use crate::ik::{Method, SolverSettings};
use crate::input::{UiLayout, canvas_viewport, cursor_to_world};
use crate::plugin::{IkChain, IkChainSolver, IkControl, IkDisplay, IkJoint, IkState, IkStatus};
use crate::scene::{
    ArmLoadError, ArmNotice, ArmSource, Canvas, CompareSettings, Comparison, LoadArm,
    MAX_ITERATIONS_PER_TICK, MainArm, ResetPose, RunHistory, SCENE_ITERATIONS_PER_TICK, SaveArm,
    scene_settings, target_point,
};

/// Width of the inspector panel, logical pixels.
pub const PANEL_WIDTH: f32 = 310.0;

pub(super) fn plugin(app: &mut App) {
    app.add_plugins(EguiPlugin::default())
        .add_plugins(WorldInspectorPlugin::new().run_if(input_toggle_active(false, KeyCode::F2)))
        .init_resource::<FileField>()
        .init_resource::<EditedArm>()
        .add_systems(EguiPrimaryContextPass, inspector_panel);
}

/// The path typed into the inspector's file field.
#[derive(Resource, Debug, Clone, PartialEq, Eq)]
struct FileField(String);

impl Default for FileField {
    fn default() -> Self {
        Self("assets/my-arm.ron".into())
    }
}

/// What the file section asks for.
enum FileRequest {
    Load(std::path::PathBuf),
    Save(std::path::PathBuf),
}

/// Presets, and load/save of any path.
fn files_section(
    ui: &mut egui::Ui,
    field: &mut FileField,
    source: &ArmSource,
    notice: Option<&str>,
) -> Option<FileRequest> {
    let mut request = None;
    ui.strong("Arm files");
    let current = source.path.as_ref().map(|p| p.display().to_string());
    egui::ComboBox::from_id_salt("preset")
        .selected_text(
            PRESETS
                .iter()
                .find(|(_, path)| current.as_deref() == Some(*path))
                .map_or("preset…", |(label, _)| label),
        )
        .show_ui(ui, |ui| {
            for (label, path) in PRESETS {
                if ui
                    .selectable_label(current.as_deref() == Some(path), label)
                    .clicked()
                {
                    request = Some(FileRequest::Load(path.into()));
                }
            }
        });
    ui.horizontal(|ui| {
        ui.add(egui::TextEdit::singleline(&mut field.0).desired_width(170.0));
        if ui
            .button("Load")
            .on_hover_text("replace the arm with this file's")
            .clicked()
        {
            request = Some(FileRequest::Load(field.0.clone().into()));
        }
        if ui
            .button("Save")
            .on_hover_text("the arm with its edited limits, the target and the solver settings")
            .clicked()
        {
            request = Some(FileRequest::Save(field.0.clone().into()));
        }
    });
    if let Some(text) = notice {
        ui.weak(text);
    }
    ui.weak("The file in use reloads by itself when saved.");
    request
}

/// The main arm as the inspector shows and edits it: its chain, the plugin's state for it,
/// its history and its joints; the comparison arm beside it.
#[derive(SystemParam)]
struct ArmPanel<'w, 's> {
    main: Query<
        'w,
        's,
        (
            &'static mut IkChain,
            &'static IkChainSolver,
            &'static IkStatus,
            &'static RunHistory,
        ),
        MainArm,
    >,
    compared: Query<
        'w,
        's,
        (
            &'static mut IkChain,
            &'static IkChainSolver,
            &'static IkStatus,
            &'static Comparison,
        ),
    >,
    editing: ResMut<'w, EditedArm>,
    compare: ResMut<'w, CompareSettings>,
    joints: Query<'w, 's, (&'static Name, &'static mut IkJoint)>,
    control: ResMut<'w, IkControl>,
    display: ResMut<'w, IkDisplay>,
    reset: MessageWriter<'w, ResetPose>,
}

/// Which arm's chain the inspector's Joints and Solver sections edit.
#[derive(Resource, Debug, Default, Clone, Copy, PartialEq, Eq, Reflect)]
#[reflect(Resource)]
pub struct EditedArm {
    /// The comparison arm's (when there is one) instead of the main arm's.
    pub comparison: bool,
}

/// The overlays' switches.
#[derive(SystemParam)]
struct ViewSwitches<'w> {
    overlays: ResMut<'w, crate::view::Overlays>,
    reach_map: ResMut<'w, crate::view::ReachMap>,
    race: ResMut<'w, crate::scene::Race>,
}

/// The arm-file section: the path typed, the last notice, and the requests it sends.
#[derive(SystemParam)]
struct FilePanel<'w> {
    field: ResMut<'w, FileField>,
    notice: Res<'w, ArmNotice>,
    source: Res<'w, ArmSource>,
    load: MessageWriter<'w, LoadArm>,
    save: MessageWriter<'w, SaveArm>,
}

/// Where the pointer is in the world, for the status's cursor line.
#[derive(SystemParam)]
struct Pointer<'w, 's> {
    canvas: Res<'w, Canvas>,
    window: Query<'w, 's, &'static Window, With<PrimaryWindow>>,
}

fn inspector_panel(
    mut contexts: EguiContexts,
    mut layout: ResMut<UiLayout>,
    mut load_error: ResMut<ArmLoadError>,
    pointer: Pointer,
    mut arm: ArmPanel,
    mut view: ViewSwitches,
    mut files: FilePanel,
) -> Result {
    let ctx = contexts.ctx_mut()?;
    let mut root = egui::Ui::new(
        ctx.clone(),
        "root".into(),
        egui::UiBuilder::new()
            .layer_id(egui::LayerId::background())
            .max_rect(ctx.viewport_rect()),
    );

    let mut banner = 0.0;
    if let Some(message) = load_error.0.clone() {
        let response = egui::Panel::top("arm_error").show_inside(&mut root, |ui| {
            ui.horizontal_wrapped(|ui| {
                ui.colored_label(egui::Color32::from_rgb(255, 110, 100), "⚠ Arm file error:");
                ui.label(message);
                if ui.button("Dismiss").clicked() {
                    load_error.0 = None;
                }
            });
        });
        banner = response.response.rect.height();
    }

    let cursor_world = pointer.window.single().ok().and_then(|w| {
        let viewport = canvas_viewport(w.size(), &layout);
        w.cursor_position()
            .and_then(|c| cursor_to_world(c, viewport, pointer.canvas.0))
    });

    let mut wants_reset = false;
    let panel = egui::Panel::right("inspector")
        .resizable(false)
        .exact_size(PANEL_WIDTH)
        .show_inside(&mut root, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| {
                ui.heading("Arm IK");
                let source = &files.source;
                ui.label(match &source.path {
                    Some(p) => format!("{} — {}", source.file.name, p.display()),
                    None => format!("{} — built in", source.file.name),
                });
                ui.separator();
                let control = &mut *arm.control;
                if let Ok((mut chain, solver, status, history)) = arm.main.single_mut() {
                    status_section(ui, &chain, solver, status, cursor_world, control.paused);
                    ui.horizontal(|ui| {
                        let label = if control.paused {
                            "▶ Resume (space)"
                        } else {
                            "⏸ Pause (space)"
                        };
                        if ui.button(label).clicked() {
                            control.paused = !control.paused;
                        }
                        if ui
                            .button("Step (.)")
                            .on_hover_text("one iteration, paused")
                            .clicked()
                        {
                            control.paused = true;
                            control.steps += 1;
                        }
                    });
                    convergence_plot(ui, history, chain.settings.threshold);
                    let mut compared = arm.compared.iter_mut().next();
                    compare_section(
                        ui,
                        &mut arm.compare,
                        compared.as_ref().map(|(_, _, s, c)| (*s, *c)),
                    );
                    let ViewSwitches { overlays, reach_map, race } = &mut view;
                    ui.horizontal(|ui| {
                        ui.label("show");
                        ui.checkbox(&mut overlays.limits, "limit arcs");
                        ui.checkbox(&mut overlays.ghost, "best pose");
                        ui.checkbox(&mut overlays.ellipse, "ellipse");
                    })
                    .response
                    .on_hover_text("limit arcs at the pivots (orange: joint at its limit), the best pose of the run, the manipulability ellipse at the tip (its axes: how far the tip moves per radian)");
                    ui.horizontal(|ui| {
                        ui.checkbox(&mut reach_map.enabled, "reachability map")
                            .on_hover_text("green: reached, amber: within 0.25, red: further, under the current limits");
                        if let Some((done, rows)) = reach_map.progress {
                            ui.add(egui::ProgressBar::new(done as f32 / rows.max(1) as f32).desired_width(110.0).show_percentage());
                        }
                    });
                    ui.checkbox(&mut race.enabled, "race every method")
                        .on_hover_text("each new run, every method from the same start towards the same target at its own preset (full steps but the report's): their distance against iteration in one plot");
                    ui.separator();
                    // The sections below edit the chain chosen here (the main arm's unless
                    // a comparison arm is there and chosen).
                    let editing = &mut arm.editing.comparison;
                    if compared.is_some() {
                        ui.horizontal(|ui| {
                            ui.label("edit");
                            ui.radio_value(editing, false, "main arm");
                            ui.radio_value(editing, true, "comparison arm");
                        })
                        .response
                        .on_hover_text("whose joints and solver settings the sections below edit; the comparison arm takes the main arm's settings, with its own method, whenever the main arm's change");
                    } else {
                        *editing = false;
                    }
                    let (edited, edited_solver) = match (*editing, compared.as_mut()) {
                        (true, Some((c, s, _, _))) => (c, *s),
                        _ => (&mut chain, solver),
                    };
                    joints_section(ui, edited_solver, &mut arm.joints, edited.settings.constraints);
                    ui.separator();
                    wants_reset |= solver_section(ui, edited, &mut arm.display.smoothing);
                }
                ui.separator();
                let FilePanel { field, notice, source, load, save } = &mut files;
                match files_section(ui, field, source, notice.0.as_deref()) {
                    Some(FileRequest::Load(path)) => {
                        load.write(LoadArm { path });
                    }
                    Some(FileRequest::Save(path)) => {
                        save.write(SaveArm { path });
                    }
                    None => {}
                }
                ui.separator();
                controls_section(ui);
            });
        });

    if wants_reset {
        arm.reset.write(ResetPose);
    }

    if layout.help {
        help_overlay(ctx, &mut layout.help);
    }
    if view.race.enabled {
        race_window(ctx, &mut view.race);
    }

    let over_window = ctx
        .input(|i| i.pointer.interact_pos())
        .and_then(|p| ctx.layer_id_at(p))
        .is_some_and(|layer| layer.order != egui::Order::Background);
    layout.right_panel = panel.response.rect.width();
    layout.top_banner = banner;
    layout.pointer_over_ui = over_window || ctx.egui_is_using_pointer();
    layout.keyboard_taken = ctx.egui_wants_keyboard_input();
    Ok(())
}

/// The comparison arm: on or off, its method, and how it is doing.
fn compare_section(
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
                for m in Method::ALL {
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
fn convergence_plot(ui: &mut egui::Ui, history: &RunHistory, threshold: f64) {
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

/// Every method with its two lines, as the help shows them.
fn method_help() -> String {
    Method::ALL
        .iter()
        .map(|m| {
            let [what, limits] = m.summary();
            format!("{}: {what}\n    {limits}", m.name())
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// The race window: every method's distance against iteration for the main arm's last
/// target, both on log scales, and how each ended.
fn race_window(ctx: &egui::Context, race: &mut crate::scene::Race) {
    use egui_plot::{Legend, Line, Plot, PlotPoints};
    let mut open = race.enabled;
    egui::Window::new("Race: every method, same start, same target")
        .open(&mut open)
        .default_pos(egui::pos2(20.0, 20.0))
        .default_width(520.0)
        .show(ctx, |ui| {
            if race.curves.is_empty() {
                ui.label("click somewhere: the next run is raced");
                return;
            }
            let log = |d: f64| d.max(1e-12).log10();
            Plot::new("race")
                .height(260.0)
                .legend(Legend::default())
                .allow_drag(false)
                .allow_zoom(false)
                .allow_scroll(false)
                .x_axis_label("iteration (log scale)")
                .y_axis_label("distance")
                .x_axis_formatter(|mark, _| format!("{:.0}", 10f64.powf(mark.value)))
                .y_axis_formatter(|mark, _| format!("1e{:.0}", mark.value))
                .show(ui, |plot| {
                    for (k, curve) in race.curves.iter().enumerate() {
                        let points: PlotPoints<'static> = curve
                            .points
                            .iter()
                            .map(|&(i, d)| [f64::from(i.max(1)).log10(), log(d)])
                            .collect();
                        plot.line(
                            Line::new(curve.method.name(), points)
                                .color(race_colour(k))
                                .width(1.5),
                        );
                    }
                });
            egui::Grid::new("race_table")
                .num_columns(4)
                .striped(true)
                .show(ui, |ui| {
                    for heading in ["method", "end", "iterations", "best distance"] {
                        ui.strong(heading);
                    }
                    ui.end_row();
                    for (k, curve) in race.curves.iter().enumerate() {
                        ui.colored_label(race_colour(k), curve.method.name());
                        ui.label(match curve.status.reason() {
                            Some(reason) => reason.to_string(),
                            None => curve.status.to_string(),
                        });
                        ui.label(curve.iterations.to_string());
                        ui.label(format!("{:.2e}", curve.distance));
                        ui.end_row();
                    }
                });
        });
    race.enabled = open;
}

/// A distinct colour for the race's k-th method.
fn race_colour(k: usize) -> egui::Color32 {
    const COLOURS: [egui::Color32; 7] = [
        egui::Color32::from_rgb(200, 200, 210),
        egui::Color32::from_rgb(90, 160, 250),
        egui::Color32::from_rgb(250, 210, 80),
        egui::Color32::from_rgb(110, 220, 120),
        egui::Color32::from_rgb(250, 120, 90),
        egui::Color32::from_rgb(200, 120, 250),
        egui::Color32::from_rgb(80, 220, 220),
    ];
    COLOURS[k % COLOURS.len()]
}

fn help_overlay(ctx: &egui::Context, open: &mut bool) {
    egui::Window::new("Controls (F1)")
        .open(open)
        .collapsible(false)
        .resizable(false)
        .anchor(egui::Align2::CENTER_CENTER, egui::vec2(-150.0, 0.0))
        .min_width(620.0)
        .max_width(620.0)
        .show(ctx, |ui| {
            // Scrolls rather than leave the screen on a small window.
            let height = (ctx.content_rect().height() - 80.0).max(120.0);
            egui::ScrollArea::vertical()
                .max_height(height)
                .show(ui, |ui| {
                    egui::Grid::new("help")
                        .num_columns(2)
                        .striped(true)
                        .show(ui, |ui| {
                            for (key, what) in CONTROLS {
                                ui.strong(key);
                                // Wrapped, so that the long rows keep the window on the screen.
                                ui.add(egui::Label::new(what).wrap());
                                ui.end_row();
                            }
                        });
                    ui.separator();
                    ui.strong("Methods (the inspector's method list and compare with)");
                    egui::Grid::new("help_methods")
                        .num_columns(2)
                        .striped(true)
                        .show(ui, |ui| {
                            for m in Method::ALL {
                                let [what, limits] = m.summary();
                                ui.strong(m.name());
                                ui.add(egui::Label::new(format!("{what}\n{limits}")).wrap());
                                ui.end_row();
                            }
                        });
                });
        });
}

/// Every control of the playground: the help overlay (F1) lists them all, the inspector's
/// Controls section the keys, and the README's table has exactly these rows (a test holds
/// it to them).
pub const CONTROLS: [(&str, &str); 16] = [
    (
        "left click",
        "move the target there (beside the square: onto its edge; on the panel: nothing); a new run starts from the current pose",
    ),
    (
        "left drag",
        "follow mode: the target follows the pointer, each move a new run from the current pose",
    ),
    ("space", "pause / resume the solver"),
    (".", "one iteration (pauses)"),
    ("R", "reset the pose to rest and solve again"),
    ("C", "joint limits on / off"),
    ("F1", "this list of controls"),
    (
        "F2",
        "world inspector: the raw components (IkJoint, IkChain, IkStatus, …), in radians",
    ),
    ("F12", "screenshot (with --screenshot PATH)"),
    ("Ctrl+Q", "quit"),
    (
        "Joints",
        "each joint's angle and limits in degrees (clockwise positive); a limit moved past the angle clamps it and the arm solves again",
    ),
    (
        "Solver",
        "method, damping, step fraction, threshold, iteration cap, stall window, restarts, iterations per tick, limits, smoothing; Reset pose, Report's method, Defaults",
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

/// How many rows of [`CONTROLS`] are keys and the mouse; the rest are the inspector's
/// sections.
const KEY_CONTROLS: usize = 10;

fn status_section(
    ui: &mut egui::Ui,
    chain: &IkChain,
    solver: &IkChainSolver,
    status: &IkStatus,
    cursor: Option<Vec2>,
    paused: bool,
) {
    let settings = &chain.settings;
    let target = target_point(chain).unwrap_or(Vec2::NAN);
    let (moving, reached, short) = (
        egui::Color32::from_rgb(250, 210, 80),
        egui::Color32::from_rgb(110, 220, 120),
        egui::Color32::from_rgb(250, 150, 70),
    );
    let (text, colour) = match status.state {
        IkState::Moving if paused => (
            "⏸ paused (space resumes)".to_owned(),
            egui::Color32::from_rgb(150, 190, 250),
        ),
        IkState::Moving if solver.searching() => {
            ("▶ searching at full steps for a way out".to_owned(), moving)
        }
        IkState::Moving | IkState::Idle => (format!("▶ {}", status.state), moving),
        IkState::Reached => (format!("✔ {}", status.state), reached),
        IkState::BestEffort(reason) => (format!("⚠ {} ({})", status.state, reason.why()), short),
        IkState::Invalid => (
            format!("⚠ {}", status.problem.as_deref().unwrap_or("invalid")),
            short,
        ),
    };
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
fn joints_section(
    ui: &mut egui::Ui,
    solver: &IkChainSolver,
    joints: &mut Query<(&Name, &mut IkJoint)>,
    constraints: bool,
) {
    ui.strong("Joints (degrees, clockwise positive)");
    egui::Grid::new("joints")
        .num_columns(4)
        .striped(true)
        .show(ui, |ui| {
            ui.label("joint");
            ui.label("angle");
            ui.label("min");
            ui.label("max");
            ui.end_row();
            for entity in solver.joints() {
                let Ok((name, mut joint)) = joints.get_mut(*entity) else {
                    continue;
                };
                ui.label(name.as_str());
                ui.label(degrees_label(f64::from(joint.angle)));
                let mut min = joint.min.to_degrees();
                let mut max = joint.max.to_degrees();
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
                ui.end_row();
                if min_edit.changed() || max_edit.changed() {
                    // Keep min <= max by moving the other bound along.
                    if min_edit.changed() && min > max {
                        max = min;
                    }
                    if max_edit.changed() && max < min {
                        min = max;
                    }
                    joint.min = min.to_radians();
                    joint.max = max.to_radians();
                    if constraints {
                        joint.angle = joint.limits().clamp(f64::from(joint.angle)) as f32;
                    }
                }
            }
        });
}

/// The main chain's solver settings and iterations per tick, and the display's smoothing;
/// a changed setting starts a new run (the plugin sees it). Returns whether to reset the
/// pose.
fn solver_section(ui: &mut egui::Ui, chain: &mut Mut<IkChain>, smoothing: &mut bool) -> bool {
    let mut reset = false;
    // Edited on a copy and written back only when changed, so that an untouched panel
    // leaves the chain unchanged.
    let mut settings: SolverSettings = chain.settings;
    let mut per_tick = chain.iterations_per_tick;
    ui.strong("Solver");
    egui::Grid::new("solver").num_columns(2).show(ui, |ui| {
        ui.label("method").on_hover_text(method_help());
        egui::ComboBox::from_id_salt("method")
            .selected_text(settings.method.name())
            .show_ui(ui, |ui| {
                for m in Method::ALL {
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
            egui::Slider::new(&mut per_tick, 1..=MAX_ITERATIONS_PER_TICK)
                .logarithmic(true),
        );
        ui.end_row();
    });
    ui.checkbox(&mut settings.constraints, "joint limits (constraints)");
    ui.checkbox(smoothing, "smooth display between ticks");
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
            settings = SolverSettings {
                constraints: settings.constraints,
                ..SolverSettings::report()
            };
        }
        if ui.button("Defaults").clicked() {
            settings = scene_settings(Method::default());
            per_tick = SCENE_ITERATIONS_PER_TICK;
        }
    });
    if settings != chain.settings {
        chain.settings = settings;
    }
    if per_tick != chain.iterations_per_tick {
        chain.iterations_per_tick = per_tick;
    }
    reset
}

/// The keys and the mouse, from [`CONTROLS`].
fn controls_section(ui: &mut egui::Ui) {
    ui.strong("Controls");
    // Wrapped rows, not a grid: a grid's cells do not wrap, and its width would widen the
    // panel (whose width the canvas's framing takes).
    for (key, what) in &CONTROLS[..KEY_CONTROLS] {
        ui.horizontal_wrapped(|ui| {
            ui.strong(*key);
            ui.label(*what);
        });
    }
}

/// An angle in radians as the inspector shows it: degrees to one decimal, never "-0.0" (a
/// joint resting a hair's breadth below 0 at its limit reads 0.0).
fn degrees_label(radians: f64) -> String {
    let tenths = (radians.to_degrees() * 10.0).round();
    // Adding 0.0 turns −0.0 into +0.0.
    format!("{:7.1}", tenths / 10.0 + 0.0)
}

#[cfg(test)]
mod tests {
    use super::{CONTROLS, KEY_CONTROLS, degrees_label};

    /// The README's table of controls is this one: the same rows, in the same order.
    #[test]
    fn the_readme_lists_exactly_the_controls() {
        let readme = include_str!("../../README.md");
        let start = readme
            .find("| control | what it does |")
            .expect("the README has a table of controls");
        let rows: Vec<&str> = readme[start..]
            .lines()
            .skip(2)
            .take_while(|l| l.starts_with('|'))
            .collect();
        let expected: Vec<String> = CONTROLS
            .iter()
            .enumerate()
            .map(|(i, (key, what))| {
                let key = if i < KEY_CONTROLS {
                    key.to_string()
                } else {
                    format!("inspector → {key}")
                };
                format!("| {key} | {what} |")
            })
            .collect();
        assert_eq!(rows, expected);
    }

    #[test]
    fn angles_read_in_degrees_without_a_negative_zero() {
        assert_eq!(degrees_label(-1e-9).trim(), "0.0");
        assert_eq!(degrees_label(-0.0).trim(), "0.0");
        assert_eq!(degrees_label(std::f64::consts::FRAC_PI_2).trim(), "90.0");
        assert_eq!(degrees_label(-0.8_f64.to_radians()).trim(), "-0.8");
    }
}
