//! What the scene does by itself for scripts and CI: screenshots (at a frame, and on F12),
//! exit after a number of frames or seconds (or on Ctrl+Q), frame-time figures at exit, and
//! a `ready` line on stdout giving where the canvas is on screen.

use std::path::{Path, PathBuf};
use std::time::Duration;

use bevy::app::AppExit;
use bevy::diagnostic::FrameCount;
use bevy::prelude::*;
use bevy::render::view::screenshot::{Screenshot, save_to_disk};

use bevy::window::{PrimaryWindow, WindowResized};

use crate::cli::SceneOptions;
use crate::controls::{self, Action};
use crate::input::{UiLayout, canvas_viewport, world_to_cursor};
use crate::scene::{Arm, Canvas, MainArm, SolverTiming};
use bevy_ik2d::plugin::{IkChainSolver, IkStatus};

/// The automation asked for on the command line.
#[derive(Resource, Debug, Clone, Default)]
pub struct Automation {
    /// Base path of screenshots.
    pub screenshot: Option<PathBuf>,
    /// Frame at which to take one.
    pub screenshot_frame: Option<u32>,
    /// Frame after which to exit.
    pub exit_after_frames: Option<u32>,
    /// Seconds after which to exit.
    pub exit_after_seconds: Option<f64>,
    /// Print frame-time figures at exit.
    pub frame_stats: bool,
}

impl From<&SceneOptions> for Automation {
    fn from(o: &SceneOptions) -> Self {
        Self {
            screenshot: o.screenshot.clone(),
            screenshot_frame: o.screenshot_frame,
            exit_after_frames: o.exit_after_frames,
            exit_after_seconds: o.exit_after_seconds,
            frame_stats: o.frame_stats,
        }
    }
}

/// Frame times seen so far, and screenshots taken.
#[derive(Resource, Debug, Default)]
struct Record {
    frames: Vec<Duration>,
    solver: Vec<Duration>,
    key_shots: u32,
    announced_ready: bool,
}

pub(super) fn plugin(app: &mut App) {
    app.init_resource::<Automation>()
        .init_resource::<Record>()
        .add_systems(
            Last,
            (
                record,
                report_runs,
                report_still,
                report_resizes,
                take_screenshots,
                exit_when_done,
            )
                .chain(),
        );
}

/// The `k`-th F12 screenshot's path: `shot.png` → `shot-k.png`.
pub fn numbered(path: &Path, k: u32) -> PathBuf {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "screenshot".into());
    let ext = path
        .extension()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "png".into());
    path.with_file_name(format!("{stem}-{k}.{ext}"))
}

/// Frame at which the scene says it is ready: the panel has been laid out by then.
const READY_FRAME: u32 = 5;

fn record(
    time: Res<Time<Real>>,
    frame: Res<FrameCount>,
    timing: Res<SolverTiming>,
    layout: Res<UiLayout>,
    canvas: Res<Canvas>,
    window: Query<&Window, With<PrimaryWindow>>,
    mut rec: ResMut<Record>,
) {
    // The first frames include start-up work; they say nothing of the steady frame rate.
    if frame.0 > 10 {
        rec.frames.push(time.delta());
        rec.solver.push(timing.this_frame);
    }
    if frame.0 >= READY_FRAME && !rec.announced_ready {
        rec.announced_ready = true;
        // Where the canvas is on screen, so that scripts can click world points.
        if let Ok(window) = window.single() {
            let viewport = canvas_viewport(window.size(), &layout);
            let c = canvas.0;
            let top_left = world_to_cursor(Vec2::new(c.min.x, c.max.y), viewport, c);
            let bottom_right = world_to_cursor(Vec2::new(c.max.x, c.min.y), viewport, c);
            println!(
                "arm_ik: ready canvas_px={},{},{},{} world={},{},{},{} panel_px={}",
                top_left.x,
                top_left.y,
                bottom_right.x,
                bottom_right.y,
                c.min.x,
                c.min.y,
                c.max.x,
                c.max.y,
                layout.right_panel
            );
        }
    }
}

/// Prints a line when a run ends, so a script can wait for the arm to settle.
fn report_runs(arms: Query<(&IkChainSolver, &IkStatus), With<Arm>>, mut reported: Local<Vec<u64>>) {
    reported.resize(arms.iter().len(), 0);
    for ((solver, status), last) in arms.iter().zip(reported.iter_mut()) {
        let Some(run) = status.state.run_status() else {
            continue;
        };
        if run.is_finished() && *last != status.runs {
            *last = status.runs;
            let t = solver.target();
            println!(
                "arm_ik: run {} target={},{} distance={} iterations={} restarts={}",
                run.name(),
                t.x,
                t.y,
                status.distance,
                status.iterations,
                status.restarts
            );
        }
    }
}

/// Prints `arm_ik: drawn still` when the main arm's drawn hand (its `GlobalTransform`, as
/// the frame shows it) stops moving: a script waits for that before a screenshot, rather
/// than for a while.
fn report_still(
    arms: Query<&GlobalTransform, (With<IkChainSolver>, MainArm)>,
    mut last: Local<Option<Vec3>>,
    mut moving: Local<bool>,
) {
    let Ok(hand) = arms.single() else {
        return;
    };
    let now = hand.translation();
    let moved = last.is_none_or(|was| was != now);
    *last = Some(now);
    if moved {
        *moving = true;
    } else if std::mem::take(&mut *moving) {
        println!("arm_ik: drawn still");
    }
}

/// Prints a line when the window's size changes, so a script can wait for a resize to
/// take effect.
fn report_resizes(mut resized: MessageReader<WindowResized>) {
    for r in resized.read() {
        println!("arm_ik: window {}x{}", r.width, r.height);
    }
}

fn take_screenshots(
    mut commands: Commands,
    frame: Res<FrameCount>,
    keys: Option<Res<ButtonInput<KeyCode>>>,
    auto: Res<Automation>,
    mut rec: ResMut<Record>,
) {
    let Some(base) = &auto.screenshot else {
        return;
    };
    let mut shoot = |path: PathBuf| {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty())
            && let Err(e) = std::fs::create_dir_all(dir)
        {
            error!("cannot create {} for screenshots: {e}", dir.display());
            return;
        }
        println!("arm_ik: screenshot {}", path.display());
        commands
            .spawn(Screenshot::primary_window())
            .observe(save_to_disk(path));
    };
    if auto.screenshot_frame == Some(frame.0) {
        shoot(base.clone());
    }
    if keys.is_some_and(|k| controls::just_pressed(&k, Action::Screenshot)) {
        rec.key_shots += 1;
        shoot(numbered(base, rec.key_shots));
    }
}

fn exit_when_done(
    frame: Res<FrameCount>,
    time: Res<Time<Real>>,
    keys: Option<Res<ButtonInput<KeyCode>>>,
    auto: Res<Automation>,
    rec: Res<Record>,
    mut exit: MessageWriter<AppExit>,
) {
    let by_frames = auto.exit_after_frames.is_some_and(|n| frame.0 >= n);
    let by_time = auto
        .exit_after_seconds
        .is_some_and(|s| time.elapsed_secs_f64() >= s);
    let by_key = keys.is_some_and(|k| controls::just_pressed(&k, Action::Quit));
    if !(by_frames || by_time || by_key) {
        return;
    }
    if auto.frame_stats {
        print_stats(&rec);
    }
    exit.write(AppExit::Success);
}

/// Median and 99th percentile, milliseconds.
fn percentiles(samples: &[Duration]) -> Option<(f64, f64)> {
    if samples.is_empty() {
        return None;
    }
    let mut ms: Vec<f64> = samples.iter().map(|d| d.as_secs_f64() * 1e3).collect();
    ms.sort_by(f64::total_cmp);
    let at = |q: f64| ms[((ms.len() - 1) as f64 * q).round() as usize];
    Some((at(0.5), at(0.99)))
}

fn print_stats(rec: &Record) {
    let Some((median, p99)) = percentiles(&rec.frames) else {
        println!("arm_ik: frame stats: no frames recorded");
        return;
    };
    let (solver_median, solver_p99) = percentiles(&rec.solver).unwrap_or((0.0, 0.0));
    let total: f64 = rec.frames.iter().map(Duration::as_secs_f64).sum();
    let solver_total: f64 = rec.solver.iter().map(Duration::as_secs_f64).sum();
    println!(
        "arm_ik: frame stats: {} frames, frame time median {median:.2} ms, p99 {p99:.2} ms; \
         solver median {solver_median:.4} ms, p99 {solver_p99:.4} ms, {:.3} % of frame time",
        rec.frames.len(),
        100.0 * solver_total / total.max(f64::MIN_POSITIVE)
    );
}
