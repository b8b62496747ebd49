//! The windows over the canvas: the help overlay (F1) and the race of every method.

use bevy_egui::egui;

use crate::controls;
use bevy_ik2d::solver::Method;

/// The race window: every method's distance against iteration for the main arm's last
/// target, both on log scales, and how each ended.
pub(super) fn race_window(ctx: &egui::Context, race: &mut crate::scene::Race) {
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
pub(super) fn race_colour(k: usize) -> egui::Color32 {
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

pub(super) fn help_overlay(ctx: &egui::Context, open: &mut bool) {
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
                            let inspector = controls::INSPECTOR
                                .iter()
                                .map(|&(section, what)| (section, what));
                            for (key, what) in controls::input_rows().chain(inspector) {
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
