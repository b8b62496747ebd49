//! The egui inspector: run status, solver settings, per-joint limits, and an optional
//! world inspector (F2). Systems run in `EguiPrimaryContextPass`.

use bevy::input::common_conditions::input_toggle_active;
use bevy::prelude::*;
use bevy::window::PrimaryWindow;
use bevy_egui::{EguiContexts, EguiPlugin, EguiPrimaryContextPass, egui};
use bevy_inspector_egui::quick::WorldInspectorPlugin;

use bevy::ecs::system::SystemParam;

use crate::arm_file::PRESETS;
use crate::controls::{self, Action};
use crate::input::{UiLayout, canvas_viewport, cursor_to_world};
use crate::scene::{
    ArmLoadError, ArmNotice, ArmSource, Canvas, CompareSettings, Comparison, LoadArm, MainArm,
    ResetPose, RunHistory, SaveArm,
};
use bevy_ik2d::plugin::{IkChain, IkChainSolver, IkControl, IkDisplay, IkJoint, IkStatus};

mod sections;
mod windows;

use sections::{
    GoalComponents, GoalEdit, compare_section, controls_section, convergence_plot, goals_section,
    joints_section, motion_section, solver_section, status_section,
};
use windows::{help_overlay, race_window};

/// Width of the inspector panel, logical pixels.
pub const PANEL_WIDTH: f32 = 310.0;

pub(super) fn plugin(app: &mut App) {
    app.add_plugins(EguiPlugin::default())
        .add_plugins(WorldInspectorPlugin::new().run_if(input_toggle_active(
            false,
            controls::key_of(Action::WorldInspector),
        )))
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
            Entity,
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
            Entity,
            &'static mut IkChain,
            &'static IkChainSolver,
            &'static IkStatus,
            &'static Comparison,
        ),
    >,
    /// The goals of the chain the sections edit, written back by commands (a goal turned
    /// off is a component removed).
    goals: Query<'w, 's, GoalComponents<'static>>,
    commands: Commands<'w, 's>,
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
    tour: ResMut<'w, crate::scene::FigureEight>,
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

    let banner = error_banner(&mut root, &mut load_error);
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
                wants_reset = arm_sections(ui, &mut arm, &mut view, cursor_world);
                ui.separator();
                file_buttons(ui, &mut files);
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

/// The arm file's error across the top, until dismissed; returns its height (0 without).
fn error_banner(root: &mut egui::Ui, load_error: &mut ArmLoadError) -> f32 {
    let Some(message) = load_error.0.clone() else {
        return 0.0;
    };
    let response = egui::Panel::top("arm_error").show_inside(root, |ui| {
        ui.horizontal_wrapped(|ui| {
            ui.colored_label(egui::Color32::from_rgb(255, 110, 100), "⚠ Arm file error:");
            ui.label(message);
            if ui.button("Dismiss").clicked() {
                load_error.0 = None;
            }
        });
    });
    response.response.rect.height()
}

/// The main arm's sections: its status, pause and step, convergence, comparison, the
/// view's switches, and the joints, goals, motion and solver of the arm chosen to edit.
/// Returns whether the pose is to be reset.
fn arm_sections(
    ui: &mut egui::Ui,
    arm: &mut ArmPanel,
    view: &mut ViewSwitches,
    cursor_world: Option<Vec2>,
) -> bool {
    let control = &mut *arm.control;
    let Ok((main, mut chain, solver, status, history)) = arm.main.single_mut() else {
        return false;
    };
    status_section(ui, &chain, solver, status, cursor_world, control.paused);
    pause_buttons(ui, control);
    convergence_plot(ui, history, f64::from(chain.settings.threshold));
    let mut compared = arm.compared.iter_mut().next();
    compare_section(
        ui,
        &mut arm.compare,
        compared.as_ref().map(|(_, _, _, s, c)| (*s, *c)),
    );
    view_switches(ui, view);
    ui.separator();
    // The sections below edit the chain chosen here (the main arm's unless a comparison
    // arm is there and chosen).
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
    let (entity, edited, edited_solver) = match (*editing, compared.as_mut()) {
        (true, Some((e, c, s, _, _))) => (*e, c, *s),
        _ => (main, &mut chain, solver),
    };
    joints_section(
        ui,
        edited_solver,
        &mut arm.joints,
        edited.settings.constraints,
    );
    ui.separator();
    if let Ok(components) = arm.goals.get(entity) {
        let before = GoalEdit::of(components);
        let mut goals = before;
        goals_section(ui, &mut goals);
        ui.separator();
        motion_section(ui, edited, &mut goals, &mut view.tour);
        goals.apply(before, &mut arm.commands.entity(entity));
    }
    ui.separator();
    solver_section(ui, edited, &mut arm.display.interpolate)
}

/// Pause or resume, and one step.
fn pause_buttons(ui: &mut egui::Ui, control: &mut IkControl) {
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
}

/// What the canvas shows besides the arm: overlays, the reachability map, the race.
fn view_switches(ui: &mut egui::Ui, view: &mut ViewSwitches) {
    let ViewSwitches {
        overlays,
        reach_map,
        race,
        ..
    } = view;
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
            .on_hover_text(
                "green: reached, amber: within 0.25, red: further, under the current limits",
            );
        if let Some((done, rows)) = reach_map.progress {
            ui.add(
                egui::ProgressBar::new(done as f32 / rows.max(1) as f32)
                    .desired_width(110.0)
                    .show_percentage(),
            );
        }
    });
    ui.checkbox(&mut race.enabled, "race every method")
        .on_hover_text("each new run, every method from the same start towards the same target at its own preset (full steps but the report's): their distance against iteration in one plot");
}

/// The file field with load and save, their requests sent as events.
fn file_buttons(ui: &mut egui::Ui, files: &mut FilePanel) {
    let FilePanel {
        field,
        notice,
        source,
        load,
        save,
    } = files;
    match files_section(ui, field, source, notice.0.as_deref()) {
        Some(FileRequest::Load(path)) => {
            load.write(LoadArm { path });
        }
        Some(FileRequest::Save(path)) => {
            save.write(SaveArm { path });
        }
        None => {}
    }
}
