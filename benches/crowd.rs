//! `cargo bench --bench crowd`: the plugin with crowds of chains, as a game runs it.
//!
//! Each chain is the report's five-link arm under its own turned body, reaching for its
//! own ball entity: `MinimalPlugins` + `TransformPlugin` + `IkPlugin`, one fixed tick an
//! `app.update()`. Three cases at 1, 100, 1,000, 10,000 and 100,000 chains:
//!
//! - **sleeping**: every ball still and every chain at rest on it;
//! - **tracking**: every ball moving a little each tick (along a small circle);
//! - **reaching**: every ball jumping between two reachable points, each staying put for
//!   half a second (32 ticks), a chain's jumps at its own ticks: each jump a full-step run
//!   of several iterations in one tick;
//! - **searching**: every chain on a new target from the rest pose at the report's 1/100
//!   step, eight iterations a tick (so that every chain is still searching).
//!
//! Every case runs with the plugin's SIMD lanes on (`IkLanes::ON`); tracking and reaching
//! run again in the same world with them off (`tracking*`, `reaching*`) and as the plugin
//! chooses by default (`tracking~`, `reaching~`: `IkLaneMode::Auto`), side by side.
//! Reaching's bare loop is one run a chain either way.
//!
//! Beside each, the **bare loop**: the same runs and the same following of the shown pose
//! in plain vectors split over every core, without the ECS. Where the row's runs are in
//! lanes (tracking with the lanes on), so are the bare loop's: the lane kernel in shards of
//! 256 chains, each chain starting its run in its slot and taking its lane's result, as the
//! plugin's lanes do. The searching case's runs are paced (the report's 1/100 step), which
//! the lanes do not run: its bare loop is one run a chain. The IK's time is that of its
//! systems alone (`IkSystems::Prepare` and `Solve`, plus `Frame` and `Display`), from stamps at the
//! set boundaries; medians over the measured ticks. The floor (`no-IK upd`) is the same
//! world without the IK, its joints turned a little each tick by a plain system. Bytes per
//! chain: the heap the world holds with the IK, less the same world without it, a chain.
//!
//! After each count's rows, the **stages** of tracking and reaching: each case again, in a
//! world of its own with `IkDiagnosticsPlugin` and its stage clock on, each stage's CPU time a tick over the threads
//! (a tick's gather, start and iterate, then a frame's gather, start, iterate, follow and
//! write; means over the measured ticks) and its share of their sum, beside the IK's time
//! with the clock on (which reads the clock a few times a chain).
//!
//! Last, the frame step's own rows: 100 to 100,000 three-joint arms after balls moved in
//! `Update` at 60 frames a second over the 64 Hz fixed clock, ms a tick and ms a frame (the
//! scenes of `crates/bevy_ik2d/tests/plugin/harness/frames.rs`).
//!
//! `ARM_IK_CROWD_MAX=N` stops at N chains, `ARM_IK_CROWD_ONLY=1000,3000` runs those counts
//! alone (any counts), `ARM_IK_CROWD_CASES=sleeping,tracking` those cases (`frame`: the
//! frame step's row); `ARM_IK_CROWD_TICKS=N` measures N ticks a case;
//! `ARM_IK_CROWD_LANES=on` (`off`, `auto`) runs every case in that lane mode alone, its
//! bytes a chain included.

#[path = "../crates/bevy_ik2d/tests/plugin/harness/mod.rs"]
mod harness;

use std::time::Instant;

use arm_ik::arm_file::ArmFile;
use arm_ik::scene::{SCENE_ITERATIONS_PER_TICK, scene_settings};
use bevy::diagnostic::DiagnosticsStore;
use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use bevy_ik2d::plugin::IkSystems;
use bevy_ik2d::prelude::*;
use bevy_ik2d::solver::lanes::Lanes;
use bevy_ik2d::solver::{
    self, Chain, ChainRun, Method, Point, Solve, SolverSettings, SplitMix64 as Rng,
};

#[path = "common/heap.rs"]
mod heap;
use heap::live_bytes;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        f64::NAN
    } else {
        v[v.len() / 2]
    }
}

/// The three cases.
#[derive(Clone, Copy, PartialEq, Debug)]
enum Case {
    Sleeping,
    Tracking,
    Reaching,
    Searching,
}

impl Case {
    fn name(self) -> &'static str {
        match self {
            Case::Sleeping => "sleeping",
            Case::Tracking => "tracking",
            Case::Reaching => "reaching",
            Case::Searching => "searching",
        }
    }
}

/// The circle a tracking ball moves along, in its chain's frame: radius and radians a tick
/// (a ball moves about 0.6 % of the arm's reach a tick).
const TRACK_RADIUS: f64 = 0.15;
const TRACK_TURN: f64 = 0.15;

/// Ticks a reaching chain's target stays put before it jumps (half a second at 64 Hz).
const REACH_TICKS: u32 = 32;

/// A chain's body, its target in the body's frame, the other target it reaches for and its
/// phase.
#[derive(Clone, Copy)]
struct Seat {
    body: Transform,
    target: Point,
    other: Point,
    phase: f64,
}

impl Seat {
    fn target_at(&self, tick: u32, case: Case) -> Point {
        match case {
            Case::Tracking => {
                let a = self.phase + TRACK_TURN * f64::from(tick);
                self.target + Point::new(a.cos(), a.sin()) * TRACK_RADIUS
            }
            Case::Reaching => {
                // Each chain jumps at its own tick, so that every tick has its share.
                let offset = (self.phase / std::f64::consts::TAU * f64::from(REACH_TICKS)) as u32;
                if ((tick + offset) / REACH_TICKS).is_multiple_of(2) {
                    self.target
                } else {
                    self.other
                }
            }
            _ => self.target,
        }
    }

    fn world(&self, p: Point) -> Vec3 {
        self.body
            .transform_point(Vec3::new(p.x as f32, p.y as f32, 0.0))
    }
}

fn seats(chain: &Chain, n: usize) -> Vec<Seat> {
    let mut rng = Rng::new(0xC80D_2026 ^ n as u64);
    let mut others = Rng::new(0x07E2_2026 ^ n as u64);
    let side = (n as f64).sqrt().ceil() as usize;
    (0..n)
        .map(|i| {
            // Inside the reach by more than the tracking circle, so that the circle can be
            // followed.
            let reachable = |rng: &mut Rng| {
                let pose = solver::random_pose(chain, rng);
                let target = chain.tip(&pose);
                let from_base = target - chain.base;
                let room = chain.reach() - TRACK_RADIUS - 0.05;
                if from_base.length() > room {
                    chain.base + from_base * (room / from_base.length())
                } else {
                    target
                }
            };
            let target = reachable(&mut rng);
            // From a stream of its own, so that the other cases' seats stay as they were.
            let other = reachable(&mut others);
            Seat {
                body: Transform::from_xyz((i % side) as f32 * 10.0, (i / side) as f32 * 10.0, 0.0)
                    .with_rotation(Quat::from_rotation_z(0.3 + 0.01 * (i % 97) as f32)),
                target,
                other,
                phase: rng.range(0.0, std::f64::consts::TAU),
            }
        })
        .collect()
}

/// A ball a chain reaches for.
#[derive(Component)]
struct Ball(usize);

#[derive(Resource)]
struct Crowd {
    seats: Vec<Seat>,
    case: Case,
    tick: u32,
}

fn move_balls(mut crowd: ResMut<Crowd>, mut balls: Query<(&Ball, &mut Transform)>) {
    crowd.tick += 1;
    let case = crowd.case;
    if !matches!(case, Case::Tracking | Case::Reaching) {
        return;
    }
    let crowd = &*crowd;
    balls.par_iter_mut().for_each(|(ball, mut transform)| {
        let seat = &crowd.seats[ball.0];
        // Written only when it moves, as a game's would be.
        let at = seat.world(seat.target_at(crowd.tick, case));
        if transform.translation != at {
            transform.translation = at;
        }
    });
}

/// The floor's own work in the world without the IK: every joint turned a little each
/// tick by a plain system, so that its update writes and propagates every joint's
/// `Transform` as the IK's does (the links are the only entities with a parent).
fn turn_joints(crowd: Res<Crowd>, mut joints: Query<&mut Transform, With<ChildOf>>) {
    let angle = 0.001 * (crowd.tick % 100) as f32;
    joints.par_iter_mut().for_each(|mut transform| {
        transform.rotation = Quat::from_rotation_z(angle);
    });
}

/// Wall-clock instants at the plugin's set boundaries in the last update: before Prepare,
/// after Prepare, after Solve, before Frame, after Display.
#[derive(Resource, Default)]
struct Stamps([Option<Instant>; 5]);

fn stamp<const K: usize>(mut stamps: ResMut<Stamps>) {
    stamps.0[K] = Some(Instant::now());
}

fn span(stamps: &Stamps, a: usize, b: usize) -> f64 {
    match (stamps.0[a], stamps.0[b]) {
        (Some(a), Some(b)) => b.saturating_duration_since(a).as_secs_f64() * 1e3,
        _ => 0.0,
    }
}

fn settings_for(case: Case) -> (SolverSettings, u32) {
    match case {
        Case::Searching => (scene_settings(Method::default()), SCENE_ITERATIONS_PER_TICK),
        _ => (
            SolverSettings::default(),
            IkChain::DEFAULT_ITERATIONS_PER_TICK,
        ),
    }
}

/// The world for `n` chains (or none: the same hierarchy without the IK), ticked until
/// every chain sleeps for the sleeping and tracking cases.
fn world(file: &ArmFile, crowd: Crowd, ik: bool) -> App {
    world_with(file, crowd, ik, false)
}

/// [`world`], with `IkDiagnosticsPlugin` (its stage clock off until [`stages`] turns it on)
/// if `diagnostics`.
fn world_with(file: &ArmFile, crowd: Crowd, ik: bool, diagnostics: bool) -> App {
    let chain = file.chain();
    let case = crowd.case;
    let mut app = App::new();
    app.add_plugins((MinimalPlugins.set(arm_ik::task_pools()), TransformPlugin));
    if ik {
        app.add_plugins(IkPlugin::default());
        if diagnostics {
            app.add_plugins(IkDiagnosticsPlugin);
            set_stage_clock(&mut app, false);
        }
        // `ARM_IK_CROWD_LANES=off` (or `auto`): the whole world in that mode, its bytes too.
        app.insert_resource(first_lanes());
    }
    app.init_resource::<Stamps>();
    let before_prepare = (move_balls, stamp::<0>).chain();
    if ik {
        app.add_systems(
            FixedUpdate,
            (
                before_prepare.before(IkSystems::Prepare),
                stamp::<1>
                    .after(IkSystems::Prepare)
                    .before(IkSystems::Solve),
                stamp::<2>.after(IkSystems::Solve),
            ),
        )
        .add_systems(
            PostUpdate,
            (
                stamp::<3>.before(IkSystems::Frame),
                stamp::<4>
                    .after(IkSystems::Display)
                    .before(TransformSystems::Propagate),
            ),
        );
    } else {
        app.add_systems(FixedUpdate, (before_prepare, turn_joints).chain());
    }
    let step = app.world().resource::<Time<Fixed>>().timestep();
    app.insert_resource(TimeUpdateStrategy::ManualDuration(step));
    let (settings, iterations) = settings_for(case);
    {
        let world = app.world_mut();
        for (i, seat) in crowd.seats.iter().enumerate() {
            let start = if case == Case::Searching {
                seat.target
            } else {
                seat.target_at(0, case)
            };
            let ball = world
                .spawn((Ball(i), Transform::from_translation(seat.world(start))))
                .id();
            let mut parent = world.spawn(seat.body).id();
            let mut at = Vec3::new(chain.base.x as f32, chain.base.y as f32, 0.0);
            for link in &chain.links {
                let mut e = world.spawn((Transform::from_translation(at), ChildOf(parent)));
                if ik {
                    e.insert(
                        IkJoint::new().with_limits(link.limits.min as f32, link.limits.max as f32),
                    );
                }
                parent = e.id();
                at = Vec3::new(0.0, link.length as f32, 0.0);
            }
            if ik {
                world.entity_mut(parent).insert(
                    IkChain::new(IkTarget::Entity(ball))
                        .with_offset(at.truncate())
                        .with_settings(settings)
                        .with_iterations_per_tick(iterations),
                );
            }
        }
    }
    app.insert_resource(crowd);
    app.update();
    if ik && case != Case::Searching {
        // Until every chain sleeps on its ball.
        for _ in 0..400 {
            app.update();
            let moving = app
                .world_mut()
                .query::<&IkStatus>()
                .iter(app.world())
                .filter(|s| s.state == IkState::Moving)
                .count();
            if moving == 0 {
                break;
            }
        }
    } else {
        app.update();
    }
    app
}

struct Measured {
    ik_ms: f64,
    /// Prepare, Solve (the tick's), Frame + Display.
    sets_ms: [f64; 3],
    update_ms: f64,
    moving: usize,
    reached: usize,
}

fn measure(app: &mut App, case: Case, ticks: usize) -> Measured {
    app.world_mut().resource_mut::<Crowd>().case = case;
    let mut ik = Vec::new();
    let mut sets: [Vec<f64>; 3] = Default::default();
    let mut update = Vec::new();
    for _ in 0..ticks {
        let t0 = Instant::now();
        app.update();
        update.push(t0.elapsed().as_secs_f64() * 1e3);
        let stamps = app.world().resource::<Stamps>();
        let parts = [span(stamps, 0, 1), span(stamps, 1, 2), span(stamps, 3, 4)];
        for (v, ms) in sets.iter_mut().zip(parts) {
            v.push(ms);
        }
        ik.push(parts.iter().sum());
    }
    let mut statuses = app.world_mut().query::<&IkStatus>();
    let (mut moving, mut reached) = (0, 0);
    for s in statuses.iter(app.world()) {
        moving += usize::from(s.state == IkState::Moving);
        reached += usize::from(s.state == IkState::Reached);
    }
    Measured {
        ik_ms: median(ik),
        sets_ms: sets.map(median),
        update_ms: median(update),
        moving,
        reached,
    }
}

/// One chain of the bare loop: the solver's pose, the shown one, the run, and whether it
/// has arrived (its run ended, the shown pose on it).
struct Bare {
    solved: Vec<f64>,
    shown: Vec<f64>,
    run: ChainRun,
    settled: bool,
}

impl Bare {
    /// A chain's run started from the rest pose towards its first target: at rest on it
    /// but when searching, as the plugin's chains are when measured.
    fn new(chain: &Chain, seat: &Seat, case: Case, settings: &SolverSettings, budget: u32) -> Self {
        let rest = chain.rest_pose(settings.constraints);
        let mut b = Bare {
            solved: rest.clone(),
            shown: rest,
            run: ChainRun::default(),
            settled: false,
        };
        b.run
            .start(chain, &b.solved, seat.target_at(0, case), settings)
            .expect("a finite target");
        if case != Case::Searching {
            while !b.run.status().is_finished() {
                b.run.advance(chain, &mut b.solved, settings, budget);
            }
            b.shown.clone_from(&b.solved);
            b.settled = true;
        }
        b
    }
}

/// Times `ticks` ticks of `tick` (given the tick's number, from 1, and the counter it adds
/// its chain-iterations to): the median ms a tick and the iterations a chain a tick, over
/// `chains` chains.
fn timed_ticks(
    ticks: usize,
    chains: usize,
    mut tick: impl FnMut(u32, &std::sync::atomic::AtomicU64),
) -> (f64, f64) {
    let iterations = std::sync::atomic::AtomicU64::new(0);
    let times = (1..=ticks as u32)
        .map(|n| {
            let t0 = Instant::now();
            tick(n, &iterations);
            t0.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    let iterations = iterations.into_inner() as f64 / (ticks as f64 * chains as f64);
    (median(times), iterations)
}

/// The bare loop's median tick for `case` and its mean iterations a chain a tick: the same
/// runs as the plugin's, and the shown pose following the run's best at the default speed
/// limit, in plain vectors over every core (`std::thread::scope`).
fn bare_loop(chain: &Chain, seats: &[Seat], case: Case, ticks: usize) -> (f64, f64) {
    let (settings, budget) = settings_for(case);
    let settings = settings.mended();
    let mut state: Vec<Bare> = seats
        .iter()
        .map(|seat| Bare::new(chain, seat, case, &settings, budget))
        .collect();
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let per_thread = state.len().div_ceil(threads).max(1);
    timed_ticks(ticks, seats.len(), |tick, iterations| {
        std::thread::scope(|scope| {
            for (part, seats) in state.chunks_mut(per_thread).zip(seats.chunks(per_thread)) {
                let settings = &settings;
                scope.spawn(move || {
                    let mut done = 0;
                    for (b, seat) in part.iter_mut().zip(seats) {
                        let target = seat.target_at(tick, case);
                        if case == Case::Tracking
                            || (case == Case::Reaching && target != b.run.target())
                        {
                            solver::resume_from_best(&b.run, &mut b.solved);
                            let _ = b.run.start(chain, &b.solved, target, settings);
                            b.settled = false;
                        }
                        if b.settled {
                            continue;
                        }
                        if !b.run.status().is_finished() {
                            let before = b.run.iterations();
                            b.run.advance(chain, &mut b.solved, settings, budget);
                            done += u64::from(b.run.iterations().saturating_sub(before));
                        }
                        let heading = solver::pose_to_follow(&b.run, &b.solved);
                        let share = solver::follow(
                            chain,
                            settings.constraints,
                            &mut b.shown,
                            heading,
                            |_| MAX_TURN,
                        );
                        b.settled = b.run.status().is_finished() && share >= 1.0;
                    }
                    iterations.fetch_add(done, std::sync::atomic::Ordering::Relaxed);
                });
            }
        });
    })
}

/// The most a bare loop's shown joint turns a tick: the default speed limit over a tick of
/// the 64 Hz fixed clock.
const MAX_TURN: f64 = solver::DEFAULT_MAX_SPEED / 64.0;

/// Chains a shard of the bare lanes holds, as the plugin's lanes shard a group.
const BARE_SHARD: usize = 256;

/// The bare loop with the runs in lanes, as the plugin's lanes run them (tracking: every
/// run fits them): shards of [`BARE_SHARD`] chains in a `Lanes` each, split over every core.
/// Each tick every chain starts its run in its slot from where it stands, every shard
/// iterates its budget, and each chain takes its lane's result (a lane handed to the search
/// going on in its own run) and its shown pose follows. Median tick and mean iterations a
/// chain a tick, as [`bare_loop`]'s.
fn bare_lanes(chain: &Chain, seats: &[Seat], ticks: usize) -> (f64, f64) {
    let case = Case::Tracking;
    let (settings, budget) = settings_for(case);
    let settings = settings.mended();
    // Each chain at rest on its first target, as in `bare_loop`.
    let mut shards: Vec<(Lanes, Vec<Bare>)> = seats
        .chunks(BARE_SHARD)
        .map(|part| {
            let mut lanes = Lanes::new(chain.len(), settings).expect("settings the lanes take");
            let chains = part
                .iter()
                .map(|seat| {
                    lanes.insert(chain).expect("a chain the lanes take");
                    Bare::new(chain, seat, case, &settings, budget)
                })
                .collect();
            (lanes, chains)
        })
        .collect();
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let per_thread = shards.len().div_ceil(threads).max(1);
    timed_ticks(ticks, seats.len(), |tick, iterations| {
        std::thread::scope(|scope| {
            for (part, seats) in shards
                .chunks_mut(per_thread)
                .zip(seats.chunks(per_thread * BARE_SHARD))
            {
                let settings = &settings;
                scope.spawn(move || {
                    let mut done = 0;
                    for ((lanes, chains), seats) in part.iter_mut().zip(seats.chunks(BARE_SHARD)) {
                        for (slot, (b, seat)) in chains.iter_mut().zip(seats).enumerate() {
                            solver::resume_from_best(&b.run, &mut b.solved);
                            let target = seat.target_at(tick, case);
                            b.run
                                .start_in_lanes(&b.solved, target, settings)
                                .expect("a finite target");
                            lanes
                                .start(slot, &b.solved, target, settings.threshold)
                                .expect("the slot's own run");
                        }
                        lanes.iterate(budget);
                        for (slot, b) in chains.iter_mut().enumerate() {
                            b.run
                                .take_lanes(lanes, slot, chain, &mut b.solved, settings, budget);
                            done += u64::from(b.run.iterations());
                            let heading = solver::pose_to_follow(&b.run, &b.solved);
                            solver::follow(
                                chain,
                                settings.constraints,
                                &mut b.shown,
                                heading,
                                |_| MAX_TURN,
                            );
                        }
                    }
                    iterations.fetch_add(done, std::sync::atomic::Ordering::Relaxed);
                });
            }
        });
    })
}

fn main() {
    let max: usize = std::env::var("ARM_IK_CROWD_MAX")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(100_000);
    let ticks: usize = std::env::var("ARM_IK_CROWD_TICKS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(30);
    let file = ArmFile::builtin();
    let chain = file.chain();
    println!(
        "arm_ik crowd benchmark: the report's arm under a turned body reaching for a ball entity, {} logical CPUs, {ticks} ticks a case, medians",
        std::thread::available_parallelism().map_or(0, |n| n.get())
    );
    println!(
        "  {:<10} {:>7} {:>10} {:>10} {:>10} {:>10} {:>8} {:>8} {:>11} {:>11} {:>9} {:>9}",
        "case",
        "chains",
        "IK ms",
        "ns/chain",
        "bare ms",
        "IK / bare",
        "it/tick",
        "bytes",
        "update ms",
        "no-IK upd",
        "moving",
        "reached"
    );
    println!(
        "  (IK ms: the plugin's systems, Prepare + Solve (a tick's) + Frame and Display (the frame's), whose medians follow each row;"
    );
    println!(
        "   IkLanes::ON ({}); tracking*: the same world again with them off, every chain solved on its own; tracking~: the plugin's default choice, IkLaneMode::Auto, with the chains it put in lanes below it; bare ms: the same runs without the ECS, in lanes where the row's are)",
        solver::lanes::Lanes::instructions().0
    );
    // A first world, dropped: what the first one leaves allocated for good (thread pools,
    // registries) is then not counted against either world.
    drop(world(
        &file,
        Crowd {
            seats: seats(&chain, 1),
            case: Case::Sleeping,
            tick: 0,
        },
        true,
    ));
    let only: Vec<usize> = std::env::var("ARM_IK_CROWD_ONLY")
        .ok()
        .map(|v| v.split(',').filter_map(|n| n.parse().ok()).collect())
        .unwrap_or_default();
    // The largest count's bytes a chain, and the bare loop's searching (n, ms, iterations).
    let mut largest_bytes = None;
    let mut searching = None;
    let counts = if only.is_empty() {
        vec![1, 100, 1_000, 10_000, 100_000]
    } else {
        only.clone()
    };
    for n in counts {
        if n > max {
            break;
        }
        let seats = seats(&chain, n);
        // The same hierarchy without the IK: the heap it holds and its update's time.
        let heap0 = live_bytes();
        let mut bare_world = world(
            &file,
            Crowd {
                seats: seats.clone(),
                case: Case::Sleeping,
                tick: 0,
            },
            false,
        );
        let bare_heap = live_bytes() - heap0;
        let bare_tables = table_bytes(bare_world.world());
        let bare_update = measure(&mut bare_world, Case::Tracking, ticks).update_ms;
        drop(bare_world);

        let heap0 = live_bytes();
        let mut app = world(
            &file,
            Crowd {
                seats: seats.clone(),
                case: Case::Sleeping,
                tick: 0,
            },
            true,
        );
        let bytes = (live_bytes() - heap0 - bare_heap) as f64 / n as f64;
        largest_bytes = Some((n, bytes));
        if n == max.min(10_000) || only.len() == 1 {
            where_bytes_go(app.world(), n, bytes, bare_tables);
        }
        for case in [Case::Sleeping, Case::Tracking] {
            if !wanted(case) {
                continue;
            }
            let bare = || bare_loop(&chain, &seats, case, ticks);
            if case != Case::Tracking || lanes_wanted(IkLaneMode::On) {
                let m = measure(&mut app, case, ticks);
                // Beside the bare loop that runs as the row's chains do: tracking's in lanes.
                let beside = if case == Case::Tracking {
                    bare_lanes(&chain, &seats, ticks)
                } else {
                    bare()
                };
                row(case.name(), n, &m, beside, bytes, bare_update);
            }
            if case != Case::Tracking {
                continue;
            }
            // The same world on, every chain on its own, then as the plugin chooses.
            for (mode, name) in [
                (IkLaneMode::Off, "tracking*"),
                (IkLaneMode::Auto, "tracking~"),
            ] {
                if lanes_wanted(mode) {
                    app.world_mut().resource_mut::<IkLanes>().mode = mode;
                    let m = measure(&mut app, case, ticks);
                    // Auto's bare loop runs as its chains do: in lanes where most of them are.
                    let laned = (mode == IkLaneMode::Auto).then(|| in_lanes(&mut app));
                    let beside = match laned {
                        Some(laned) if laned * 2 > n => bare_lanes(&chain, &seats, ticks),
                        _ => bare(),
                    };
                    row(name, n, &m, beside, bytes, bare_update);
                    if let Some(laned) = laned {
                        print_in_lanes(name, laned, n);
                    }
                }
            }
            app.insert_resource(first_lanes());
        }
        if wanted(Case::Reaching) {
            // Targets that jump: a run of several iterations in one tick for each jump, the
            // lanes on and then off in the same world, beside one run a chain.
            let bare = bare_loop(&chain, &seats, Case::Reaching, ticks);
            // Past the first jumps, which come all at once for the chains whose other target
            // is due.
            measure(&mut app, Case::Reaching, REACH_TICKS as usize);
            for (mode, name) in [
                (IkLaneMode::On, "reaching"),
                (IkLaneMode::Off, "reaching*"),
                (IkLaneMode::Auto, "reaching~"),
            ] {
                if lanes_wanted(mode) {
                    app.world_mut().resource_mut::<IkLanes>().mode = mode;
                    let m = measure(&mut app, Case::Reaching, ticks);
                    row(name, n, &m, bare, bytes, bare_update);
                    if mode == IkLaneMode::Auto {
                        print_in_lanes(name, in_lanes(&mut app), n);
                    }
                }
            }
            app.insert_resource(first_lanes());
        }
        drop(app);
        // In a world of their own, the diagnostics' systems in it: the rows' worlds are
        // those of a game without them.
        if wanted(Case::Tracking) || wanted(Case::Reaching) {
            let crowd = Crowd {
                seats: seats.clone(),
                case: Case::Sleeping,
                tick: 0,
            };
            let mut app = world_with(&file, crowd, true, true);
            for case in [Case::Tracking, Case::Reaching] {
                for (mode, star) in [(IkLaneMode::On, ""), (IkLaneMode::Off, "*")] {
                    if wanted(case) && lanes_wanted(mode) {
                        app.world_mut().resource_mut::<IkLanes>().mode = mode;
                        stages(&mut app, &format!("{}{star}", case.name()), case, ticks);
                    }
                }
            }
        }
        if !wanted(Case::Searching) {
            continue;
        }
        let mut app = world(
            &file,
            Crowd {
                seats: seats.clone(),
                case: Case::Searching,
                tick: 0,
            },
            true,
        );
        let m = measure(&mut app, Case::Searching, ticks);
        let bare = bare_loop(&chain, &seats, Case::Searching, ticks);
        searching = Some((n, bare));
        row(Case::Searching.name(), n, &m, bare, bytes, bare_update);
    }
    limits(&chain, largest_bytes, searching);
    let frames_wanted =
        std::env::var("ARM_IK_CROWD_CASES").map_or(true, |v| v.split(',').any(|c| c == "frame"));
    if frames_wanted {
        // The frame step's rows at the counts of the rows above.
        let counts: Vec<usize> = [100, 1_000, 10_000, 100_000]
            .into_iter()
            .filter(|&n| n <= max && (only.is_empty() || only.contains(&n)))
            .collect();
        harness::frames::print_frame_costs(&counts);
    }
}

/// Floating-point operations in one `limit-aware` iteration on the report's five-link arm,
/// counted from the code: five headings' sine and cosine by the polynomial kernels (a
/// reduction of 9 and two degree-13 polynomials of 14 each: 37 a heading, 185), forward
/// kinematics (5 + 20), the Jacobian's columns (10), J Jᵀ (30), the damping and its
/// eigenvalue test (18), the 2×2 solve (15), each joint's change (15), two passes of limit
/// tests (20), the clamp and the motion (15), the distance (6): about 340.
const ITERATION_FLOPS: f64 = 340.0;

/// f64 operations a core can issue a cycle with AVX2 (four lanes) on two vector ports;
/// Rust fuses no multiply-add by itself, so FMA does not double it.
const FLOPS_A_CYCLE: f64 = 8.0;

/// The change ticks a table keeps for each of its components, beside the component.
const TICKS: usize = 2 * std::mem::size_of::<bevy::ecs::change_detection::Tick>();

/// The bytes the ECS tables hold, and those of the tables left empty (entities moved out
/// when components were inserted keep their old table's capacity): each table's entity
/// capacity times its row (each column's component, its added and changed ticks, and the
/// entity).
fn table_bytes(world: &World) -> (usize, usize) {
    let mut all = 0;
    let mut empty = 0;
    for table in world.storages().tables.iter() {
        let bytes = table.capacity() * row_bytes(world, table);
        all += bytes;
        if table.is_empty() {
            empty += bytes;
        }
    }
    (all, empty)
}

/// A table's row bytes: its components', their ticks, and the entity's own.
fn row_bytes(world: &World, table: &bevy::ecs::storage::Table) -> usize {
    std::mem::size_of::<Entity>()
        + world
            .components()
            .iter_registered()
            .filter(|info| table.has_column(info.id()))
            .map(|info| info.layout().size() + TICKS)
            .sum::<usize>()
}

/// Where a chain's heap bytes go: the ECS tables' growth over the world without chains
/// (the IK's components and their change ticks, at the tables' capacity), the IK's own
/// components among them, and the rest (the heap behind the components, the lanes).
fn where_bytes_go(world: &World, n: usize, bytes: f64, bare_tables: (usize, usize)) {
    let (all, empty) = table_bytes(world);
    let tables = (all as f64 - bare_tables.0 as f64) / n as f64;
    let empty = (empty as f64 - bare_tables.1 as f64) / n as f64;
    let mut own: Vec<(String, f64)> = world
        .components()
        .iter_registered()
        .filter(|info| info.name().to_string().starts_with("bevy_ik2d"))
        .map(|info| {
            let held: usize = world
                .storages()
                .tables
                .iter()
                .filter(|table| table.has_column(info.id()))
                .map(|table| table.capacity() * (info.layout().size() + TICKS))
                .sum();
            let name = info.name().to_string();
            let short = name.rsplit("::").next().unwrap_or(&name).to_string();
            (short, held as f64 / n as f64)
        })
        .filter(|(_, b)| *b > 0.0)
        .collect();
    own.sort_by(|a, b| b.1.total_cmp(&a.1));
    let listed: Vec<String> = own.iter().map(|(c, b)| format!("{c} {b:.0}")).collect();
    // The IK's sparse sets (not the resources, one row each): their dense columns at their
    // length (their capacity is not public), each row a component, its ticks and its
    // entity, beside an index as long as the world's entities.
    let entities = world.entities().len() as usize;
    let mut sparse: Vec<(String, f64)> = world
        .storages()
        .sparse_sets
        .iter()
        .filter_map(|(id, set)| {
            let info = world.components().get_info(id)?;
            let name = info.name().to_string();
            if !name.starts_with("bevy_ik2d") || set.len() <= 1 {
                return None;
            }
            let short = name.rsplit("::").next().unwrap_or(&name).to_string();
            let row = info.layout().size() + TICKS + std::mem::size_of::<Entity>();
            let held = set.len() * row + entities * std::mem::size_of::<u32>();
            Some((short, held as f64 / n as f64))
        })
        .filter(|(_, b)| *b > 0.0)
        .collect();
    sparse.sort_by(|a, b| b.1.total_cmp(&a.1));
    let in_sparse: f64 = sparse.iter().map(|(_, b)| b).sum();
    let sparse: Vec<String> = sparse.iter().map(|(c, b)| format!("{c} {b:.0}")).collect();
    println!(
        "  where a chain's {bytes:.0} bytes go at {n} chains: {tables:.0} in the ECS tables' growth (columns at capacity, change ticks included; {empty:.0} of it in tables the entities left when the plugin's components were inserted; the IK's columns, in every table that has them: {}), about {in_sparse:.0} in sparse sets (at their length: {}), {:.0} elsewhere (the heap behind the components, the lanes); IkChainSolver is {} bytes inline",
        listed.join(", "),
        sparse.join(", "),
        bytes - tables - in_sparse,
        std::mem::size_of::<IkChainSolver>()
    );
}

/// What bounds the figures above on this machine, estimated and measured side by side:
/// the memory a tick streams if it touches each chain's bytes once, and the arithmetic of
/// an iteration at the CPU's peak beside what the bare loop's iterations took.
fn limits(chain: &Chain, largest: Option<(usize, f64)>, searching: Option<(usize, (f64, f64))>) {
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    println!("what limits it on this machine:");
    if let Some((n, bytes)) = largest {
        let size = (bytes.max(1.0) * n as f64) as usize;
        let from = vec![1u8; size];
        let mut to = vec![0u8; size];
        let mut times = Vec::new();
        for _ in 0..5 {
            let t0 = Instant::now();
            to.copy_from_slice(std::hint::black_box(&from));
            times.push(t0.elapsed().as_secs_f64() * 1e3);
            std::hint::black_box(&to);
        }
        println!(
            "  memory: a tick that touches each of {n} chains' {bytes:.0} bytes once streams {:.0} MB; a plain copy of that much takes {:.3} ms here (median of 5, one thread)",
            size as f64 / 1e6,
            median(times)
        );
    }
    let mhz = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|info| {
            info.lines()
                .find(|l| l.starts_with("cpu MHz"))
                .and_then(|l| l.split(':').nth(1))
                .and_then(|v| v.trim().parse::<f64>().ok())
        });
    match mhz {
        Some(mhz) => println!(
            "  arithmetic: an iteration of limit-aware on the report's arm is about {ITERATION_FLOPS:.0} f64 operations; at {mhz:.0} MHz and {FLOPS_A_CYCLE:.0} a cycle (AVX2 lanes across chains) that is {:.1} ns a core",
            ITERATION_FLOPS / (FLOPS_A_CYCLE * mhz * 1e-3)
        ),
        None => println!("  arithmetic: the CPU's clock is unknown here (no /proc/cpuinfo)"),
    }
    let (iteration, jacobian) = one_run_in_cache(chain);
    println!(
        "  one run alone, in cache, on one core: {iteration:.1} ns an iteration of limit-aware at full steps, of which forward kinematics and the Jacobian {jacobian:.1} ns (medians of 5; each iteration waits on the one before, so one run leaves most of a core's lanes idle)"
    );
    if let Some((n, (bare_ms, iterations))) = searching
        && iterations > 0.0
    {
        println!(
            "  the bare loop searching {n} chains: {:.1} ns an iteration a core ({iterations:.2} iterations a chain a tick on {threads} threads, the run's bookkeeping and the shown pose's following included)",
            bare_ms * 1e6 * threads as f64 / (n as f64 * iterations)
        );
    }
}

/// One run at a time on the report's arm, from the rest pose to seeded in-limit targets at
/// the default settings, and the Jacobian alone at seeded poses: each one's ns (medians of
/// 5 rounds), with everything it touches in cache.
fn one_run_in_cache(chain: &Chain) -> (f64, f64) {
    const ROUND_ITERATIONS: u64 = 300_000;
    let settings = SolverSettings::default();
    let mut rng = Rng::new(0x0E_2026);
    let poses: Vec<Vec<f64>> = (0..1024)
        .map(|_| solver::random_pose(chain, &mut rng))
        .collect();
    let targets: Vec<Point> = poses.iter().map(|p| chain.tip(p)).collect();
    let rest = chain.rest_pose(settings.constraints);
    let mut angles = rest.clone();
    let mut run = solver::Run::default();
    let (mut iteration, mut jacobian) = (Vec::new(), Vec::new());
    let mut pivots = vec![Point::ZERO; chain.len()];
    let mut columns = vec![Point::ZERO; chain.len()];
    for _ in 0..5 {
        let mut done = 0;
        let t0 = Instant::now();
        for target in targets.iter().cycle() {
            angles.copy_from_slice(&rest);
            run.start(chain, &angles, *target, &settings)
                .expect("a finite target");
            run.finish(chain, &mut angles, &settings);
            done += u64::from(run.iterations());
            if done >= ROUND_ITERATIONS {
                break;
            }
        }
        iteration.push(t0.elapsed().as_secs_f64() * 1e9 / done as f64);
        let t0 = Instant::now();
        let mut sum = Point::ZERO;
        for _ in 0..100 {
            for pose in &poses {
                sum += chain.jacobian(std::hint::black_box(pose), &mut pivots, &mut columns);
            }
        }
        std::hint::black_box(sum);
        jacobian.push(t0.elapsed().as_secs_f64() * 1e9 / (100.0 * poses.len() as f64));
    }
    (median(iteration), median(jacobian))
}

/// Whether `ARM_IK_CROWD_LANES` (`on`, `off`, `auto`; all when unset) asks for the lanes in
/// `mode`.
fn lanes_wanted(mode: IkLaneMode) -> bool {
    let name = match mode {
        IkLaneMode::On => "on",
        IkLaneMode::Off => "off",
        IkLaneMode::Auto => "auto",
    };
    std::env::var("ARM_IK_CROWD_LANES").map_or(true, |v| v == name)
}

/// How many chains' runs are in lanes after the last tick (what [`IkLaneMode::Auto`]
/// chose).
fn in_lanes(app: &mut App) -> usize {
    let world = app.world_mut();
    world
        .query::<&IkChainSolver>()
        .iter(world)
        .filter(|solver| solver.in_lanes())
        .count()
}

/// The line below an Auto row: how many of its `n` chains it put in lanes.
fn print_in_lanes(name: &str, laned: usize, n: usize) {
    println!("    {name}: {laned} of {n} chains' runs in lanes (Auto's choice)");
}

/// The lanes a world starts with: on, unless `ARM_IK_CROWD_LANES` names another mode.
fn first_lanes() -> IkLanes {
    let mode = [IkLaneMode::On, IkLaneMode::Off, IkLaneMode::Auto]
        .into_iter()
        .find(|&mode| lanes_wanted(mode))
        .unwrap_or(IkLaneMode::On);
    IkLanes {
        mode,
        ..IkLanes::default()
    }
}

/// Whether `ARM_IK_CROWD_CASES` (a comma-separated list; all when unset) asks for `case`.
fn wanted(case: Case) -> bool {
    std::env::var("ARM_IK_CROWD_CASES").map_or(true, |v| v.split(',').any(|c| c == case.name()))
}

/// Enables (or disables) every one of the IK's stage diagnostics: the plugin's stage clock
/// runs from the next update while one is enabled.
fn set_stage_clock(app: &mut App, on: bool) {
    let mut store = app.world_mut().resource_mut::<DiagnosticsStore>();
    for path in IkDiagnosticsPlugin::paths() {
        if let Some(diagnostic) = store.get_mut(&path) {
            diagnostic.is_enabled = on;
            diagnostic.clear_history();
        }
    }
}

/// `case` measured again with the stage clock on, printed below its row: the IK's time with
/// the clock (which adds to it), and each stage's mean CPU time a tick over the threads
/// (the tick's stages, then the frame's) with its share of their sum.
fn stages(app: &mut App, name: &str, case: Case, ticks: usize) {
    set_stage_clock(app, true);
    // The clock comes on during this update: the measured ones are timed whole.
    app.update();
    set_stage_clock(app, true);
    let m = measure(app, case, ticks);
    let store = app.world().resource::<DiagnosticsStore>();
    let times: Vec<(String, f64)> = IkDiagnosticsPlugin::paths()
        .map(|path| {
            let d = store.get(&path).expect("registered");
            let ms = d.values().sum::<f64>() / d.history_len().max(1) as f64;
            (path.to_string().replace("ik/", ""), ms)
        })
        .collect();
    let total: f64 = times.iter().map(|(_, ms)| ms).sum();
    let parts: Vec<String> = times
        .iter()
        .map(|(name, ms)| format!("{name} {ms:.3} ({:.0} %)", 100.0 * ms / total))
        .collect();
    println!(
        "    stages of {name:<10} IK {:.3} ms with the clock on; CPU ms a tick: {}, sum {total:.3}",
        m.ik_ms,
        parts.join(", "),
    );
    set_stage_clock(app, false);
}

fn row(
    name: &str,
    n: usize,
    m: &Measured,
    (bare, iterations): (f64, f64),
    bytes: f64,
    bare_update: f64,
) {
    println!(
        "  {:<10} {:>7} {:>10.3} {:>10.1} {:>10.3} {:>10.2} {:>8.2} {:>8.0} {:>11.3} {:>11.3} {:>9} {:>9}   {:.3} / {:.3} / {:.3}",
        name,
        n,
        m.ik_ms,
        m.ik_ms * 1e6 / n as f64,
        bare,
        m.ik_ms / bare,
        iterations,
        bytes,
        m.update_ms,
        bare_update,
        m.moving,
        m.reached,
        m.sets_ms[0],
        m.sets_ms[1],
        m.sets_ms[2],
    );
}
