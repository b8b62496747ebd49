//! The headless scene: `MinimalPlugins` + the project's core plugin, one fixed tick per
//! `app.update()` (manual time of exactly one fixed step), no window or GPU.
//!
//! Frame timeline of every test: update N runs `SceneSystems::Input` (clicks -> `Retarget`)
//! before the fixed loop, then the fixed loop once (`SceneSystems::Requests` ->
//! `IkSystems::Prepare` -> `Solve`: `iterations_per_tick` iterations), then
//! `IkSystems::Frame`, `IkSystems::Display` and transform propagation in `PostUpdate`.

use bevy::input::ButtonState;
use bevy::input::InputPlugin;
use bevy::input::mouse::MouseButtonInput;
use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use bevy::window::{PrimaryWindow, WindowResolution};

use arm_ik::ArmIkPlugin;
use arm_ik::input::UiLayout;
use arm_ik::scene::{Arm, Comparison, RestartRun, Retarget};
use bevy_ik2d::plugin::{
    IkChain, IkChainSolver, IkControl, IkJoint, IkSettings, IkState, IkStatus, IkTarget,
};
use bevy_ik2d::solver::{self, RunStatus, SolverSettings};

const WINDOW: (u32, u32) = (1280, 800);

fn create_app() -> App {
    let mut app = App::new();
    app.add_plugins((MinimalPlugins, TransformPlugin, InputPlugin))
        .add_plugins(ArmIkPlugin::default());
    let step = app.world().resource::<Time<Fixed>>().timestep();
    app.insert_resource(TimeUpdateStrategy::ManualDuration(step));
    app.world_mut().spawn((
        Window {
            resolution: WindowResolution::new(WINDOW.0, WINDOW.1),
            ..default()
        },
        PrimaryWindow,
    ));
    // Startup, and the first frame whose time delta is still zero.
    app.update();
    app.update();
    app
}

/// The main arm's link entities, root first.
struct Links {
    links: Vec<Entity>,
}

/// A chain's run as its public components show it.
#[derive(Clone)]
struct RunView {
    status: RunStatus,
    distance: f64,
    best_distance: f64,
    iterations: u32,
    best_angles: Vec<f64>,
    target: solver::Point,
}

impl RunView {
    fn of(solver: &IkChainSolver, status: &IkStatus) -> Self {
        Self {
            status: status.state.run_status().unwrap_or(RunStatus::Moving),
            distance: solver.exact().distance,
            best_distance: solver.exact().best_distance,
            iterations: status.iterations,
            best_angles: solver.exact().best.to_vec(),
            target: solver.exact().target,
        }
    }
    fn status(&self) -> RunStatus {
        self.status
    }
    fn distance(&self) -> f64 {
        self.distance
    }
    fn best_distance(&self) -> f64 {
        self.best_distance
    }
    fn iterations(&self) -> u32 {
        self.iterations
    }
    fn best_angles(&self) -> &[f64] {
        &self.best_angles
    }
    fn target(&self) -> solver::Point {
        self.target
    }
}

/// What the plugin holds for the main arm.
#[derive(Clone)]
struct Solver {
    run: RunView,
    angles: Vec<f64>,
    chain: solver::Chain,
    runs_started: u64,
}

fn main_chain(app: &mut App) -> Entity {
    let mut q = app
        .world_mut()
        .query_filtered::<Entity, (With<Arm>, Without<Comparison>)>();
    q.single(app.world()).expect("one main arm")
}

fn arm(app: &mut App) -> (Links, Solver, Vec2) {
    let entity = main_chain(app);
    let world = app.world();
    let solver = world.get::<IkChainSolver>(entity).expect("measured");
    let status = world.get::<IkStatus>(entity).expect("a status");
    let chain = world.get::<IkChain>(entity).expect("a chain");
    let IkTarget::Point(target) = chain.target else {
        panic!("the scene's targets are points")
    };
    (
        Links {
            links: solver.joints().to_vec(),
        },
        Solver {
            run: RunView::of(solver, status),
            angles: solver.exact().shown.to_vec(),
            chain: solver.exact().chain.clone(),
            runs_started: status.runs,
        },
        target,
    )
}

fn joints(app: &mut App) -> Vec<IkJoint> {
    let (arm, _, _) = arm(app);
    arm.links
        .iter()
        .map(|e| *app.world().get::<IkJoint>(*e).expect("link has a joint"))
        .collect()
}

fn settings(app: &mut App) -> IkSettings {
    let entity = main_chain(app);
    app.world().get::<IkChain>(entity).unwrap().settings
}

fn set_settings(app: &mut App, settings: impl Into<IkSettings>) {
    let entity = main_chain(app);
    app.world_mut().get_mut::<IkChain>(entity).unwrap().settings = settings.into();
}

fn set_constraints(app: &mut App, on: bool) {
    let s = settings(app);
    set_settings(
        app,
        IkSettings {
            constraints: on,
            ..s
        },
    );
}

fn retarget(app: &mut App, x: f32, y: f32) {
    app.world_mut().write_message(Retarget {
        target: Vec2::new(x, y),
    });
}

/// Updates until the run ends, checking the limits at every tick; returns the final status.
fn run_to_end(app: &mut App) -> RunStatus {
    let limits_on = settings(app).constraints;
    for _ in 0..5_000 {
        app.update();
        if limits_on {
            for j in joints(app) {
                assert!(
                    j.min <= j.angle && j.angle <= j.max,
                    "angle {} outside [{}, {}]",
                    j.angle,
                    j.min,
                    j.max
                );
            }
        }
        let (_, solver, _) = arm(app);
        if solver.run.status().is_finished() {
            // One more tick so the display blend has caught up with the final pose.
            app.update();
            return solver.run.status();
        }
    }
    panic!("run did not end in 5,000 ticks");
}

fn tip_world(app: &mut App) -> Vec2 {
    let entity = main_chain(app);
    let global = app.world().get::<GlobalTransform>(entity).unwrap();
    global.translation().truncate()
}

fn solver_tip(app: &mut App) -> solver::Point {
    let (_, solver, _) = arm(app);
    solver.chain.tip(&solver.angles)
}

#[test]
fn reachable_target_is_reached_and_the_drawn_tip_is_the_solvers() {
    let mut app = create_app();
    retarget(&mut app, -1.0, 1.5);
    assert_eq!(run_to_end(&mut app), RunStatus::Reached);
    let (_, solver, _) = arm(&mut app);
    assert!(solver.run.distance() <= 1e-3, "{}", solver.run.distance());
    let drawn = tip_world(&mut app);
    let solved = solver_tip(&mut app);
    assert!(
        (drawn.x as f64 - solved.x).abs() < 1e-4 && (drawn.y as f64 - solved.y).abs() < 1e-4,
        "drawn tip {drawn} vs solver tip {solved:?}"
    );
}

#[test]
fn a_retarget_is_spread_over_ticks() {
    let mut app = create_app();
    retarget(&mut app, -1.5, 0.5);
    app.update();
    let (_, solver, _) = arm(&mut app);
    assert_eq!(solver.run.status(), RunStatus::Moving);
    let entity = main_chain(&mut app);
    let per_tick = app
        .world()
        .get::<IkChain>(entity)
        .unwrap()
        .iterations_per_tick;
    assert_eq!(solver.run.iterations(), per_tick);
}

#[test]
fn unreachable_target_ends_best_effort_nearly_straight_towards_it() {
    let mut app = create_app();
    retarget(&mut app, 4.0, 4.0);
    let status = run_to_end(&mut app);
    assert!(matches!(status, RunStatus::BestEffort(_)), "{status:?}");
    let (_, solver, target) = arm(&mut app);
    assert_eq!(solver.angles.as_slice(), solver.run.best_angles());
    let base = solver.chain.base;
    let to_target = solver::Point::new(target.x as f64, target.y as f64) - base;
    let straight = base + to_target * (solver.chain.reach() / to_target.length());
    let tip = solver_tip(&mut app);
    assert!(
        tip.distance(straight) < 0.02,
        "tip {tip:?}, straight arm would end at {straight:?}"
    );
    let drawn = tip_world(&mut app);
    assert!((drawn.x as f64 - tip.x).abs() < 1e-4 && (drawn.y as f64 - tip.y).abs() < 1e-4);
}

/// The report's figure 3: low in the right half, the limits keep the arm from bending there.
#[test]
fn figure_3_target_needs_the_constraints_off() {
    let target = (2.2, -1.6);
    let mut app = create_app();
    retarget(&mut app, target.0, target.1);
    let with_limits = run_to_end(&mut app);
    assert!(
        matches!(with_limits, RunStatus::BestEffort(_)),
        "{with_limits:?}"
    );

    let mut app = create_app();
    set_constraints(&mut app, false);
    retarget(&mut app, target.0, target.1);
    assert_eq!(run_to_end(&mut app), RunStatus::Reached);
}

fn click_at(app: &mut App, cursor: Option<Vec2>) {
    let mut q = app
        .world_mut()
        .query_filtered::<(Entity, &mut Window), With<PrimaryWindow>>();
    let (window, mut w) = q.single_mut(app.world_mut()).unwrap();
    w.set_cursor_position(cursor);
    for state in [ButtonState::Pressed, ButtonState::Released] {
        app.world_mut().write_message(MouseButtonInput {
            button: MouseButton::Left,
            state,
            window,
        });
        app.update();
    }
}

/// The window position of a world point, with no panel: 1280x800, the 7x7 canvas filling
/// the height, centred.
fn world_to_px(world: Vec2) -> Vec2 {
    let px_per_unit = WINDOW.1 as f32 / 7.0;
    Vec2::new(
        WINDOW.0 as f32 / 2.0 + (world.x - 0.5) * px_per_unit,
        WINDOW.1 as f32 / 2.0 - (world.y - 0.5) * px_per_unit,
    )
}

/// A press at `from`, the pointer moved to `to` held down, then released (world points).
fn drag(app: &mut App, from: Vec2, to: Vec2) {
    let mut q = app
        .world_mut()
        .query_filtered::<Entity, With<PrimaryWindow>>();
    let window = q.single(app.world()).unwrap();
    let at = |app: &mut App, p: Vec2| {
        app.world_mut()
            .get_mut::<Window>(window)
            .unwrap()
            .set_cursor_position(Some(world_to_px(p)));
    };
    at(app, from);
    app.world_mut().write_message(MouseButtonInput {
        button: MouseButton::Left,
        state: ButtonState::Pressed,
        window,
    });
    app.update();
    at(app, to);
    app.update();
    app.world_mut().write_message(MouseButtonInput {
        button: MouseButton::Left,
        state: ButtonState::Released,
        window,
    });
    app.update();
}

/// The handles on the canvas: a drag from the tip of the aim's arrow turns the aim towards
/// the pointer, a drag from the pole's ring moves the pole, and neither moves the target;
/// a drag anywhere else moves the target.
#[test]
fn dragging_a_handle_turns_the_aim_or_moves_the_pole() {
    use arm_ik::controls::AIM_HANDLE;
    use bevy_ik2d::plugin::{IkAim, IkAimDirection, IkBend};
    let mut app = create_app();
    let star = Vec2::new(-1.0, 1.5);
    retarget(&mut app, star.x, star.y);
    updates(&mut app, 2);
    let chain_entity = main_chain(&mut app);
    app.world_mut()
        .entity_mut(chain_entity)
        .insert((IkAim::angle(0.0), IkBend::TowardPoint(Vec2::new(2.0, -1.0))));
    app.update();
    let handle = star + Vec2::X * AIM_HANDLE;
    drag(&mut app, handle, star + Vec2::new(0.0, 0.6));
    let chain = app.world().get::<IkChain>(chain_entity).unwrap().clone();
    let aim = app.world().get::<IkAim>(chain_entity).unwrap().direction;
    let IkAimDirection::Angle(angle) = aim else {
        panic!("{aim:?}")
    };
    assert!(
        (angle - std::f32::consts::FRAC_PI_2).abs() < 1e-2,
        "{angle}"
    );
    assert_eq!(chain.target, IkTarget::Point(star));

    drag(&mut app, Vec2::new(2.0, -1.0), Vec2::new(1.5, -2.0));
    let chain = app.world().get::<IkChain>(chain_entity).unwrap().clone();
    let bend = *app.world().get::<IkBend>(chain_entity).unwrap();
    let IkBend::TowardPoint(pole) = bend else {
        panic!("{bend:?}")
    };
    assert!(pole.distance(Vec2::new(1.5, -2.0)) < 2e-2, "{pole}");
    assert_eq!(chain.target, IkTarget::Point(star));

    drag(&mut app, Vec2::new(0.0, 3.0), Vec2::new(0.5, 3.0));
    let chain = app.world().get::<IkChain>(chain_entity).unwrap().clone();
    let IkTarget::Point(moved) = chain.target else {
        panic!("{:?}", chain.target)
    };
    assert!(moved.distance(Vec2::new(0.5, 3.0)) < 2e-2, "{moved}");
}

#[test]
fn a_left_click_moves_the_target_to_the_world_point_under_the_cursor() {
    let mut app = create_app();
    // 1280x800 with no panel: the 7x7 canvas fills the height, 800/7 px per unit, centred.
    let px_per_unit = WINDOW.1 as f32 / 7.0;
    let world = Vec2::new(-1.0, 2.0);
    let cursor = Vec2::new(
        WINDOW.0 as f32 / 2.0 + (world.x - 0.5) * px_per_unit,
        WINDOW.1 as f32 / 2.0 - (world.y - 0.5) * px_per_unit,
    );
    click_at(&mut app, Some(cursor));
    let (_, solver, target) = arm(&mut app);
    assert!(target.distance(world) < 1e-3, "target {target}");
    assert!(solver.run.target().distance(solver::Point::new(-1.0, 2.0)) < 1e-3);
}

#[test]
fn clicks_without_a_cursor_or_over_the_ui_do_not_retarget() {
    let mut app = create_app();
    let (_, _, before) = arm(&mut app);
    click_at(&mut app, None);
    assert_eq!(arm(&mut app).2, before);

    app.world_mut().resource_mut::<UiLayout>().pointer_over_ui = true;
    click_at(&mut app, Some(Vec2::new(300.0, 300.0)));
    assert_eq!(arm(&mut app).2, before);

    app.world_mut().resource_mut::<UiLayout>().pointer_over_ui = false;
    app.world_mut().resource_mut::<UiLayout>().right_panel = 300.0;
    click_at(&mut app, Some(Vec2::new(1100.0, 300.0)));
    assert_eq!(arm(&mut app).2, before, "a click on the panel's area");
}

#[test]
fn editing_a_limit_clamps_the_angle_and_the_run_goes_on() {
    let mut app = create_app();
    retarget(&mut app, -1.0, 1.5);
    run_to_end(&mut app);
    let (arm_links, _, _) = arm(&mut app);
    let upper_arm = arm_links.links[1];
    let before = app.world().get::<IkJoint>(upper_arm).unwrap().angle;
    // Squeeze the upper arm's range so that its current angle lies outside it.
    let new_max = before - 0.3;
    {
        let mut joint = app.world_mut().get_mut::<IkJoint>(upper_arm).unwrap();
        joint.max = new_max;
        joint.min = new_max - 0.2;
    }
    app.world_mut().write_message(RestartRun);
    app.update();
    let after = app.world().get::<IkJoint>(upper_arm).unwrap().angle;
    assert!(
        after <= new_max,
        "angle {after} above the new max {new_max}"
    );
    let (_, solver, _) = arm(&mut app);
    assert!(
        solver.run.iterations() > 0,
        "the run restarted and iterates"
    );
    run_to_end(&mut app);
}

/// An edit made straight to an `IkJoint` mid-run (as the world inspector makes it), with no
/// restart: the solver takes the new angle and limits at the next tick, and keeps them.
#[test]
fn a_joint_edited_mid_run_reaches_the_solver_without_a_restart() {
    let mut app = create_app();
    retarget(&mut app, -1.0, 1.5);
    updates(&mut app, 5);
    app.world_mut().resource_mut::<IkControl>().paused = true;
    updates(&mut app, 2);
    let (arm_links, _, _) = arm(&mut app);
    let (upper_arm, forearm) = (arm_links.links[1], arm_links.links[2]);
    app.world_mut().get_mut::<IkJoint>(forearm).unwrap().angle = 1.0;
    app.update();
    let (_, solver, _) = arm(&mut app);
    assert_eq!(solver.angles[2], 1.0, "the solver took the edited angle");
    assert_eq!(app.world().get::<IkJoint>(forearm).unwrap().angle, 1.0);
    // Limits that leave the current angle outside: clamped into them at once.
    let before = app.world().get::<IkJoint>(upper_arm).unwrap().angle;
    let new_min = before + 0.2;
    {
        let mut joint = app.world_mut().get_mut::<IkJoint>(upper_arm).unwrap();
        joint.min = new_min;
        joint.max = before + 0.4;
    }
    app.update();
    let (_, solver, _) = arm(&mut app);
    assert_eq!(solver.chain.links[1].limits.min, f64::from(new_min));
    assert_eq!(
        solver.angles[1],
        f64::from(new_min),
        "clamped to the new min"
    );
    assert_eq!(
        app.world().get::<IkJoint>(upper_arm).unwrap().angle,
        new_min
    );
    // The run goes on from there within the new limits.
    app.world_mut().resource_mut::<IkControl>().paused = false;
    run_to_end(&mut app);
    let (_, solver, _) = arm(&mut app);
    assert!(solver.run.iterations() > 0);
}

/// The same solver behind the scene and the command line: the report's method spread over
/// fixed ticks lands on exactly the angles `solve --method report` finds on the chain the
/// scene measured from its links' `Transform`s — which is the arm file's chain to f32
/// precision.
#[test]
fn report_method_in_the_scene_matches_solve_on_the_command_line() {
    use arm_ik::arm_file::{ArmFile, angle_to_file};
    use arm_ik::cli::solve::{solve_one, start_pose};

    // Exactly representable in f32, so the scene's target is the command line's.
    let target = (-1.25_f32, 1.75_f32);
    let mut app = create_app();
    set_settings(&mut app, SolverSettings::report());
    app.update();
    retarget(&mut app, target.0, target.1);
    run_to_end(&mut app);
    let (_, scene, _) = arm(&mut app);

    let file = ArmFile::builtin();
    let from_file = file.chain();
    assert_eq!(scene.chain.len(), from_file.len());
    assert!(scene.chain.base.distance(from_file.base) < 1e-6);
    for (measured, defined) in scene.chain.links.iter().zip(&from_file.links) {
        assert!((measured.length - defined.length).abs() < 1e-6);
        assert!((measured.limits.min - defined.limits.min).abs() < 1e-6);
        assert!((measured.limits.max - defined.limits.max).abs() < 1e-6);
    }
    let start = start_pose(&scene.chain, &file, None, true).unwrap();
    let cli = solve_one(
        &scene.chain,
        &start,
        solver::Point::new(target.0 as f64, target.1 as f64),
        &SolverSettings::report(),
    )
    .unwrap();
    let scene_deg: Vec<f64> = scene.angles.iter().map(|&a| angle_to_file(a)).collect();
    assert_eq!(
        scene_deg, cli.angles_deg,
        "scene {scene_deg:?} vs command line {:?}",
        cli.angles_deg
    );
    assert_eq!(scene.run.iterations(), cli.iterations);
}

fn temp_dir(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("arm_ik-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn app_with_arm(path: &std::path::Path) -> App {
    let mut app = App::new();
    app.add_plugins((MinimalPlugins, TransformPlugin, InputPlugin))
        .add_plugins(ArmIkPlugin {
            arm: Some(path.to_path_buf()),
        });
    let step = app.world().resource::<Time<Fixed>>().timestep();
    app.insert_resource(TimeUpdateStrategy::ManualDuration(step));
    update_until(&mut app, "the arm file to load", |app| {
        let mut arms = app.world_mut().query_filtered::<(), With<IkChainSolver>>();
        arms.iter(app.world()).next().is_some()
    });
    app
}

/// Updates until `done` holds, for at most 20 s of real time: asset loads and file events
/// arrive from other threads.
fn update_until(app: &mut App, what: &str, mut done: impl FnMut(&mut App) -> bool) {
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(20);
    while !done(app) {
        assert!(
            std::time::Instant::now() < deadline,
            "timed out waiting for {what}"
        );
        app.update();
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
}

fn load_error(app: &App) -> Option<String> {
    app.world()
        .resource::<arm_ik::scene::ArmLoadError>()
        .0
        .clone()
}

fn updates(app: &mut App, n: usize) {
    for _ in 0..n {
        app.update();
    }
}

/// Hot reload through the asset system: a bad save keeps the old arm and shows the error
/// naming the file and the field; a good save rebuilds the arm, keeping the target.
#[test]
fn saving_the_arm_file_reloads_it_and_a_bad_save_keeps_the_old_arm() {
    use arm_ik::arm_file::BUILTIN_ARM_RON;

    let dir = temp_dir("reload");
    let path = dir.join("arm.ron");
    std::fs::write(&path, BUILTIN_ARM_RON).unwrap();
    let mut app = app_with_arm(&path);
    retarget(&mut app, -1.0, 1.0);
    updates(&mut app, 5);
    let (_, _, target) = arm(&mut app);

    std::fs::write(&path, BUILTIN_ARM_RON.replace("reach: 3.9", "reach: -3.9")).unwrap();
    update_until(&mut app, "the bad save to be reported", |app| {
        load_error(app).is_some()
    });
    let error = load_error(&app).unwrap();
    assert!(
        error.contains(&path.display().to_string()) && error.contains("reach"),
        "{error}"
    );
    assert_eq!(joints(&mut app).len(), 5, "the old arm stays");

    let narrower = BUILTIN_ARM_RON.replace(
        "min_deg: -100.0, max_deg: 80.0",
        "min_deg: -50.0, max_deg: 40.0",
    );
    std::fs::write(&path, narrower).unwrap();
    update_until(&mut app, "the good save to be reloaded", |app| {
        load_error(app).is_none()
    });
    updates(&mut app, 2);
    // The file's clockwise [-50°, 40°] is the joint's counter-clockwise [-40°, 50°].
    let upper = joints(&mut app)[1];
    assert!(
        (f64::from(upper.min) - (-40f64).to_radians()).abs() < 1e-6
            && (f64::from(upper.max) - 50f64.to_radians()).abs() < 1e-6,
        "{upper:?}"
    );
    assert_eq!(arm(&mut app).2, target, "the target is kept");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A file that cannot be read or parsed, asked for from the scene, names itself and keeps
/// the arm; the scene starts from a bad file with the built-in arm.
#[test]
fn a_bad_arm_file_is_reported_and_the_arm_is_kept() {
    use arm_ik::arm_file::BUILTIN_ARM_RON;
    use arm_ik::scene::LoadArm;

    let dir = temp_dir("bad");
    let broken = dir.join("broken.ron");
    std::fs::write(&broken, "(name: \"x\", links: [").unwrap();
    let mut app = app_with_arm(&broken);
    let error = load_error(&app).expect("the bad start file is reported");
    assert!(
        error.contains("broken.ron") && error.contains("built-in"),
        "{error}"
    );
    assert_eq!(joints(&mut app).len(), 5, "the built-in arm");

    let good = dir.join("good.ron");
    std::fs::write(
        &good,
        BUILTIN_ARM_RON.replace("min_deg: -100.0", "min_deg: -90.0"),
    )
    .unwrap();
    app.world_mut().write_message(LoadArm { path: good });
    update_until(&mut app, "the good file", |app| load_error(app).is_none());
    let missing = dir.join("missing.ron");
    app.world_mut().write_message(LoadArm {
        path: missing.clone(),
    });
    update_until(&mut app, "the missing file to be reported", |app| {
        load_error(app).is_some()
    });
    let error = load_error(&app).unwrap();
    assert!(
        error.contains("missing.ron") && error.contains("keeping"),
        "{error}"
    );
    let upper = joints(&mut app)[1];
    assert!(
        (f64::from(upper.max) - 90f64.to_radians()).abs() < 1e-6,
        "the good arm stays: {upper:?}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Save from the scene, load it back: the same limits, target and settings.
#[test]
fn a_saved_arm_loads_back_identically() {
    use arm_ik::arm_file::BUILTIN_ARM_RON;
    use arm_ik::scene::{LoadArm, SaveArm, scene_settings};

    let dir = temp_dir("save");
    let path = dir.join("arm.ron");
    std::fs::write(&path, BUILTIN_ARM_RON).unwrap();
    let mut app = app_with_arm(&path);
    let edited = IkSettings {
        method: solver::Method::Dls,
        step_fraction: 0.05,
        restarts: 2,
        ..settings(&mut app)
    };
    set_settings(&mut app, edited);
    let (links, _, _) = arm(&mut app);
    app.world_mut()
        .get_mut::<IkJoint>(links.links[3])
        .unwrap()
        .max = 33.3_f64.to_radians() as f32;
    retarget(&mut app, -1.5, 0.25);
    updates(&mut app, 3);
    let before_joints: Vec<(f32, f32)> = joints(&mut app).iter().map(|j| (j.min, j.max)).collect();
    let before_settings = settings(&mut app);
    let before_target = arm(&mut app).2;

    let saved = dir.join("saved.ron");
    app.world_mut().write_message(SaveArm {
        path: saved.clone(),
    });
    updates(&mut app, 2);
    set_settings(&mut app, scene_settings(solver::Method::default()));
    app.world_mut().write_message(LoadArm {
        path: saved.clone(),
    });
    update_until(&mut app, "the saved file to load", |app| {
        let notice = app.world().resource::<arm_ik::scene::ArmNotice>();
        notice
            .0
            .as_deref()
            .is_some_and(|n| n.starts_with("loaded") && n.contains("saved.ron"))
    });
    updates(&mut app, 2);

    let after_joints: Vec<(f32, f32)> = joints(&mut app).iter().map(|j| (j.min, j.max)).collect();
    assert_eq!(after_joints, before_joints);
    assert_eq!(settings(&mut app), before_settings);
    assert_eq!(arm(&mut app).2, before_target);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Settings at their extremes: no panic, angles finite and within limits.
#[test]
fn extreme_settings_do_not_break_the_scene() {
    use arm_ik::scene::{SCENE_ITERATIONS_PER_TICK, scene_settings};

    let base = IkSettings::from(scene_settings(solver::Method::default()));
    let per_tick = SCENE_ITERATIONS_PER_TICK;
    let extremes = [
        (
            IkSettings {
                threshold: 0.0,
                ..base
            },
            per_tick,
        ),
        (
            IkSettings {
                max_iterations: 0,
                ..base
            },
            per_tick,
        ),
        (
            IkSettings {
                max_iterations: u32::MAX,
                stall_window: 0,
                ..base
            },
            per_tick,
        ),
        (base, u32::MAX),
        (base, 0),
        (
            IkSettings {
                damping: 0.0,
                ..base
            },
            per_tick,
        ),
        (
            IkSettings {
                damping: 1e9,
                ..base
            },
            per_tick,
        ),
        (
            IkSettings {
                damping: f32::NAN,
                step_fraction: f32::NAN,
                threshold: f32::NAN,
                ..base
            },
            per_tick,
        ),
        (
            IkSettings {
                step_fraction: 0.0,
                ..base
            },
            per_tick,
        ),
        (
            IkSettings::for_method(solver::Method::PseudoInverse),
            per_tick,
        ),
    ];
    for (settings, per_tick) in extremes {
        let mut app = create_app();
        let entity = main_chain(&mut app);
        {
            let mut chain = app.world_mut().get_mut::<IkChain>(entity).unwrap();
            chain.settings = settings;
            chain.iterations_per_tick = per_tick;
        }
        let (links, _, _) = arm(&mut app);
        {
            // min = max for one joint.
            let mut joint = app.world_mut().get_mut::<IkJoint>(links.links[2]).unwrap();
            joint.min = -0.5;
            joint.max = -0.5;
        }
        app.world_mut().write_message(RestartRun);
        retarget(&mut app, 3.5, -2.5);
        updates(&mut app, 20);
        for j in joints(&mut app) {
            assert!(
                j.angle.is_finite() && j.min <= j.angle && j.angle <= j.max,
                "{settings:?} {per_tick}: {j:?}"
            );
        }
    }
}

/// The convergence plot's data: the run's distances from its start, iterations increasing,
/// ending at the run's final distance; the run before kept as the previous one.
#[test]
fn the_convergence_history_follows_the_run() {
    use arm_ik::scene::RunHistory;

    let mut app = create_app();
    retarget(&mut app, -1.0, 1.5);
    run_to_end(&mut app);
    retarget(&mut app, -1.5, 0.5);
    run_to_end(&mut app);
    let mut q = app
        .world_mut()
        .query::<(&RunHistory, &IkChainSolver, &IkStatus)>();
    let (history, solver, status) = q.single(app.world()).unwrap();
    let solver = Solver {
        run: RunView::of(solver, status),
        angles: solver.exact().shown.to_vec(),
        chain: solver.exact().chain.clone(),
        runs_started: 0,
    };
    let first = history.current.first().copied().unwrap();
    let last = history.current.last().copied().unwrap();
    assert_eq!(first.0, 0);
    assert!(
        first.1 > 1.0,
        "starts at the retarget's distance, {first:?}"
    );
    assert_eq!(last, (solver.run.iterations(), solver.run.distance()));
    assert!(history.current.windows(2).all(|w| w[0].0 < w[1].0));
    assert!(!history.previous.is_empty(), "the previous run is kept");
    assert!(
        history.previous.last().unwrap().1 <= 1e-3,
        "which was reached"
    );
}

/// Follow mode: holding the button and moving drags the target; each move starts a new run
/// from the current pose (a warm start), so a small move costs few iterations.
#[test]
fn dragging_moves_the_target_and_each_run_starts_from_the_current_pose() {
    let mut app = create_app();
    let px_per_unit = WINDOW.1 as f32 / 7.0;
    let to_px = |x: f32, y: f32| {
        Vec2::new(
            WINDOW.0 as f32 / 2.0 + (x - 0.5) * px_per_unit,
            WINDOW.1 as f32 / 2.0 - (y - 0.5) * px_per_unit,
        )
    };
    let window = {
        let mut q = app
            .world_mut()
            .query_filtered::<Entity, With<PrimaryWindow>>();
        q.single(app.world()).unwrap()
    };
    let set_cursor = |app: &mut App, p: Vec2| {
        let mut w = app.world_mut().get_mut::<Window>(window).unwrap();
        w.set_cursor_position(Some(p));
    };
    set_cursor(&mut app, to_px(-1.0, 1.5));
    app.world_mut().write_message(MouseButtonInput {
        button: MouseButton::Left,
        state: ButtonState::Pressed,
        window,
    });
    app.update();
    run_to_end(&mut app);
    let cold = arm(&mut app).1.run.iterations();
    let settled: Vec<f32> = joints(&mut app).iter().map(|j| j.angle).collect();
    // Drag a little while holding the button.
    set_cursor(&mut app, to_px(-1.05, 1.45));
    app.update();
    let (_, solver, target) = arm(&mut app);
    assert!(
        target.distance(Vec2::new(-1.05, 1.45)) < 1e-2,
        "the target follows: {target}"
    );
    assert!(solver.run.iterations() <= 8, "one tick into the new run");
    let moved: f32 = joints(&mut app)
        .iter()
        .zip(&settled)
        .map(|(j, a)| (j.angle - a).abs())
        .fold(0.0, f32::max);
    assert!(
        moved < 0.05,
        "warm start: the arm went on from where it was ({moved} rad)"
    );
    assert_eq!(run_to_end(&mut app), RunStatus::Reached);
    let (_, solver, _) = arm(&mut app);
    assert!(
        solver.run.iterations() < cold,
        "a small drag costs less than the run from rest: {} vs {cold}",
        solver.run.iterations()
    );
    // Released: moving the cursor no longer moves the target.
    app.world_mut().write_message(MouseButtonInput {
        button: MouseButton::Left,
        state: ButtonState::Released,
        window,
    });
    app.update();
    set_cursor(&mut app, to_px(1.0, 1.0));
    app.update();
    assert!(arm(&mut app).2.distance(Vec2::new(-1.05, 1.45)) < 1e-2);
}

/// Space pauses, `.` steps exactly one iteration, C turns the limits off, R resets.
#[test]
fn keyboard_pauses_steps_and_toggles() {
    let mut app = create_app();
    use bevy::input::keyboard::{Key, KeyboardInput};
    let window = {
        let mut q = app
            .world_mut()
            .query_filtered::<Entity, With<PrimaryWindow>>();
        q.single(app.world()).unwrap()
    };
    // Through the input path, as a key press from the window would come.
    let press = move |app: &mut App, key: KeyCode| {
        for state in [ButtonState::Pressed, ButtonState::Released] {
            app.world_mut().write_message(KeyboardInput {
                key_code: key,
                logical_key: Key::Unidentified(bevy::input::keyboard::NativeKey::Unidentified),
                state,
                text: None,
                repeat: false,
                window,
            });
            app.update();
        }
    };
    retarget(&mut app, -1.0, 1.5);
    app.update();
    press(&mut app, KeyCode::Space);
    let before = arm(&mut app).1.run.iterations();
    updates(&mut app, 5);
    assert_eq!(arm(&mut app).1.run.iterations(), before, "paused");
    press(&mut app, KeyCode::Period);
    updates(&mut app, 3);
    assert_eq!(arm(&mut app).1.run.iterations(), before + 1, "one step");
    press(&mut app, KeyCode::Space);
    updates(&mut app, 2);
    assert!(arm(&mut app).1.run.iterations() > before + 1, "resumed");

    assert!(settings(&mut app).constraints);
    press(&mut app, KeyCode::KeyC);
    assert!(!settings(&mut app).constraints);
    let runs = arm(&mut app).1.runs_started;
    press(&mut app, KeyCode::KeyR);
    let (_, solver, _) = arm(&mut app);
    assert!(solver.runs_started > runs, "R starts a new run");
    // Two ticks after the reset, the arm is still near the straight rest pose.
    let bent: f32 = joints(&mut app)
        .iter()
        .map(|j| j.angle.abs())
        .fold(0.0, f32::max);
    assert!(bent < 0.2, "reset to rest: largest angle {bent}");
}

/// Compare: a second arm with the report's method starts from the main arm's pose and
/// solves the same target; near the report's hard corner it ends further away.
#[test]
fn the_comparison_arm_solves_the_same_target_from_the_same_start() {
    use arm_ik::scene::CompareSettings;

    let mut app = create_app();
    retarget(&mut app, -1.0, 1.5);
    run_to_end(&mut app);
    *app.world_mut().resource_mut::<CompareSettings>() = CompareSettings {
        enabled: true,
        method: solver::Method::PseudoInverse,
    };
    updates(&mut app, 2);
    let main_pose: Vec<f32> = joints(&mut app).iter().map(|j| j.angle).collect();
    let mut q = app
        .world_mut()
        .query::<(&IkChainSolver, &Comparison, &IkChain)>();
    let (solver, comparison, chain) = q.single(app.world()).expect("a comparison arm");
    assert_eq!(comparison.method, solver::Method::PseudoInverse);
    assert_eq!(
        chain.target,
        IkTarget::Point(Vec2::new(-1.0, 1.5)),
        "the same target"
    );
    for (a, b) in solver.exact().best.iter().zip(&main_pose) {
        assert!(
            (a - f64::from(*b)).abs() < 1e-6,
            "started from the main arm's pose"
        );
    }

    retarget(&mut app, 1.8, -0.6);
    run_to_end(&mut app);
    for _ in 0..2_000 {
        let mut q = app.world_mut().query::<&IkStatus>();
        if q.iter(app.world()).all(|s| s.state.is_finished()) {
            break;
        }
        app.update();
    }
    let main = arm(&mut app).1.run.best_distance();
    let mut q = app
        .world_mut()
        .query::<(&IkChainSolver, &IkStatus, &Comparison)>();
    let (report, status, _) = q.single(app.world()).unwrap();
    assert!(status.state.is_finished());
    assert!(
        main <= report.exact().best_distance + 1e-9,
        "limit-aware {main} vs report {}",
        report.exact().best_distance
    );
}

/// The comparison arm runs every method: each ends its run towards an easy target with
/// every joint of both arms in its limits at every tick, and reaches it.
#[test]
fn the_comparison_arm_runs_every_method_within_limits() {
    use arm_ik::scene::CompareSettings;
    use bevy_ik2d::plugin::IkJointOf;

    for method in solver::Method::ALL {
        let mut app = create_app();
        // Bent first: the report's undamped method cannot leave the straight rest pose.
        retarget(&mut app, -1.0, 1.5);
        run_to_end(&mut app);
        *app.world_mut().resource_mut::<CompareSettings>() = CompareSettings {
            enabled: true,
            method,
        };
        updates(&mut app, 2);
        retarget(&mut app, -0.6, 2.0);
        let mut ended = false;
        for _ in 0..3_000 {
            app.update();
            let mut q = app.world_mut().query::<(&IkJoint, &IkJointOf)>();
            for (joint, _) in q.iter(app.world()) {
                assert!(
                    joint.angle >= joint.min - 1e-6 && joint.angle <= joint.max + 1e-6,
                    "{method:?}: {} outside [{}, {}]",
                    joint.angle,
                    joint.min,
                    joint.max
                );
            }
            let mut q = app.world_mut().query::<(&IkStatus, &Comparison)>();
            let (status, comparison) = q.single(app.world()).expect("a comparison arm");
            assert_eq!(comparison.method, method);
            if status.state.is_finished() {
                ended = true;
                assert!(
                    status.state == IkState::Reached,
                    "{method:?}: {:?} at {}",
                    status.state,
                    status.best_distance
                );
                break;
            }
        }
        assert!(ended, "{method:?} did not end");
    }
}

/// The solver systems' time is measured in every frame that runs a fixed tick (the
/// frame-time figures and the benchmark's many-arms section read it).
#[test]
fn the_solver_time_of_a_tick_is_measured() {
    use arm_ik::scene::SolverTiming;

    let mut app = create_app();
    retarget(&mut app, -1.0, 1.5);
    app.update();
    let spent = app.world().resource::<SolverTiming>().this_frame;
    assert!(spent > std::time::Duration::ZERO, "{spent:?}");
}

/// The comparison arm is a chain of its own: an edit of its settings stands, until the main
/// arm's settings change and it takes them again with its own method.
#[test]
fn the_comparison_arm_keeps_its_own_edits_until_the_main_arms_change() {
    use arm_ik::scene::CompareSettings;

    let mut app = create_app();
    *app.world_mut().resource_mut::<CompareSettings>() = CompareSettings {
        enabled: true,
        method: solver::Method::Dls,
    };
    updates(&mut app, 3);
    let compared = {
        let mut q = app.world_mut().query_filtered::<Entity, With<Comparison>>();
        q.single(app.world()).expect("a comparison arm")
    };
    let threshold =
        |app: &App, e: Entity| app.world().get::<IkChain>(e).unwrap().settings.threshold;
    app.world_mut()
        .get_mut::<IkChain>(compared)
        .unwrap()
        .settings
        .threshold = 0.01;
    updates(&mut app, 3);
    assert_eq!(threshold(&app, compared), 0.01, "its own edit stands");

    let main = IkSettings {
        threshold: 0.002,
        ..settings(&mut app)
    };
    set_settings(&mut app, main);
    updates(&mut app, 2);
    assert_eq!(
        threshold(&app, compared),
        0.002,
        "it follows the main arm's change"
    );
    let method = app
        .world()
        .get::<IkChain>(compared)
        .unwrap()
        .settings
        .method;
    assert_eq!(method, solver::Method::Dls, "with its own method");
}

/// The race: each new run of the main arm races every method from its start pose towards
/// its target; the curves start at the run's start distance and end at each method's best.
#[test]
fn the_race_runs_every_method_from_the_main_arms_start() {
    use arm_ik::scene::Race;

    let mut app = create_app();
    app.world_mut().resource_mut::<Race>().enabled = true;
    for target in [(-1.0, 1.5), (1.8, -0.6)] {
        let start_distance = {
            let (_, solver, _) = arm(&mut app);
            let tip = solver.chain.tip(&solver.angles);
            tip.distance(solver::Point::new(target.0, target.1))
        };
        retarget(&mut app, target.0 as f32, target.1 as f32);
        app.update();
        let race = app.world().resource::<Race>().clone();
        let methods: Vec<solver::Method> = race.curves.iter().map(|c| c.method).collect();
        assert_eq!(methods, solver::Method::ITERATIVE.to_vec());
        for curve in &race.curves {
            let (first, last) = (curve.points[0], *curve.points.last().unwrap());
            assert!(
                (first.1 - start_distance).abs() < 1e-5,
                "{:?} starts at {} not {start_distance}",
                curve.method,
                first.1
            );
            assert_eq!(last, (curve.iterations, curve.distance));
            assert!(curve.status.is_finished() && curve.distance.is_finite());
        }
        let aware = &race.curves[2];
        assert_eq!(aware.method, solver::Method::LimitAware);
        assert!(
            race.curves
                .iter()
                .all(|c| aware.distance <= c.distance + 1e-9)
        );
        run_to_end(&mut app);
    }
}

/// The figure-eight tour (E): switched on, the star moves along the eight around where it
/// stood, by the tick's time, and the main arm follows it with its tip's trail recorded;
/// switched off, the star stays where it was and the trail is cleared.
#[test]
fn the_figure_eight_tour_moves_the_star_and_records_the_tips_trail() {
    use arm_ik::scene::{FigureEight, TipTrail};

    let mut app = create_app();
    retarget(&mut app, -0.5, 1.5);
    run_to_end(&mut app);
    let star = Vec2::new(-0.5, 1.5);
    app.world_mut()
        .resource_mut::<FigureEight>()
        .toggle(Some(star));
    let step = app
        .world()
        .resource::<Time<Fixed>>()
        .timestep()
        .as_secs_f32();
    let mut seen = Vec::new();
    // A whole loop (four seconds at 64 ticks a second).
    for tick in 1..=256 {
        app.update();
        let tour = *app.world().resource::<FigureEight>();
        let phase = std::f32::consts::TAU * step * tick as f32 / tour.period;
        let off = (tour.phase - phase).rem_euclid(std::f32::consts::TAU);
        assert!(
            off.min(std::f32::consts::TAU - off) < 1e-3,
            "tick {tick}: {} vs {phase}",
            tour.phase
        );
        let entity = main_chain(&mut app);
        let target = app.world().get::<IkChain>(entity).unwrap().target;
        assert_eq!(target, IkTarget::Point(tour.point(tour.phase)));
        seen.push(tour.point(tour.phase));
    }
    assert!(seen[0].distance(star) < 0.1);
    let (xs, ys): (Vec<f32>, Vec<f32>) = seen.iter().map(|p| (p.x, p.y)).unzip();
    let width =
        xs.iter().cloned().fold(f32::MIN, f32::max) - xs.iter().cloned().fold(f32::MAX, f32::min);
    let height =
        ys.iter().cloned().fold(f32::MIN, f32::max) - ys.iter().cloned().fold(f32::MAX, f32::min);
    let half = app.world().resource::<FigureEight>().half_width;
    assert!(
        (width - 2.0 * half).abs() < 0.05 && (height - half).abs() < 0.05,
        "{width} x {height}"
    );
    let trail = app.world().resource::<TipTrail>().0.clone();
    assert!(trail.len() >= 100, "{} points", trail.len());
    assert!(
        trail
            .iter()
            .all(|p| p.is_finite() && p.distance(star) < 2.0 * half + 0.5)
    );

    let at = seen.last().copied().unwrap();
    app.world_mut().resource_mut::<FigureEight>().toggle(None);
    updates(&mut app, 3);
    let entity = main_chain(&mut app);
    assert_eq!(
        app.world().get::<IkChain>(entity).unwrap().target,
        IkTarget::Point(at)
    );
    assert!(app.world().resource::<TipTrail>().0.is_empty());
}
