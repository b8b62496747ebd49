//! Crowds in lanes: the tick's iterations of every chain the lanes can run
//! ([`solver::lanes`](crate::solver::lanes)) run there, chains of one shape side by side in SIMD lanes, instead
//! of one chain at a time.
//!
//! A run goes in lanes when it starts at a tick with `limit-aware` at full steps, its limits
//! on, three to [`MAX_LANE_JOINTS`] joints and no bend, aim or posture, and
//! [`IkLanes`] lets it: always, or under
//! [`IkLaneMode::Auto`] where enough runs of its shape
//! started at the last tick ([`LaneGate`]; the runs it turns away are counted too). Every
//! other run (and every run the frame starts, which solves one chain warm) is the chain's
//! own [`ChainRun`](crate::solver::ChainRun)'s. Its group is its shape (joint count,
//! settings, iterations a tick), split in shards of [`SHARD`] chains that run in parallel.
//!
//! The solve stage goes over the chains three times:
//! 1. in parallel, each chain read as before; a run started in lanes is noted with its
//!    slot, start pose and target ([`LaneShards::note`]);
//! 2. the noted runs start in their slots (a chain without one gets one first) and every
//!    shard with a chain due iterates, shards in parallel ([`LaneShards::run`]);
//! 3. in parallel, each chain whose lane ran takes its pose, status and figures
//!    ([`LaneShards::take`]). A lane whose first attempt ends short where the run would
//!    restart from other poses hands its chain over to a single-chain run, which takes
//!    it on from there as it would have gone on alone.

use std::sync::atomic::{AtomicBool, Ordering};

use bevy::ecs::entity::EntityHashMap;
use bevy::prelude::*;
use bevy::tasks::ComputeTaskPool;
use bevy::utils::Parallel;

use crate::plugin::components::IkChain;
use crate::plugin::diagnostics::{Stage, StageClock};
use crate::plugin::resources::{IkLaneMode, IkLanes};
use crate::plugin::solve::read::{LaneGate, frame_settings, iterate_chain};
use crate::plugin::state::{IkChainSolver, LaneSlot};
use crate::solver::lanes::{LaneStatus, Lanes, MAX_LANE_JOINTS};
use crate::solver::{Point, Solve, SolverSettings};

/// Chains a shard of a group holds: shards iterate in parallel, so that a crowd of one
/// shape uses every thread, and each is large enough for its moving lanes to gather.
pub(in crate::plugin) const SHARD: usize = 256;

/// What makes chains one group: they run in lockstep.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Shape {
    joints: usize,
    /// The frame settings, but for the threshold (each lane has its own).
    settings: SolverSettings,
    budget: u32,
}

impl Shape {
    fn of(solver: &IkChainSolver, budget: u32) -> (Self, f64) {
        let settings = frame_settings(&solver.settings, solver.scale, solver.joints.len());
        let shape = Self {
            joints: solver.joints.len(),
            settings: SolverSettings {
                threshold: 0.0,
                ..settings
            },
            budget,
        };
        (shape, settings.threshold)
    }
}

struct Shard {
    lanes: Lanes,
    /// Each slot's chain (`Entity::PLACEHOLDER` where free).
    owners: Vec<Entity>,
    /// Whether a chain of the shard runs at this tick (noted in parallel).
    due: AtomicBool,
    /// The runs to start in the shard at this tick: indices into [`LaneShards::started`]
    /// (kept between ticks, so that their memory is reused).
    starting: Vec<u32>,
}

impl Shard {
    /// Starts the shard's runs noted at this tick (its indices into `started`), then
    /// iterates its lanes up to `budget`.
    fn start_and_iterate(&mut self, started: &[Start], budget: u32, clock: &StageClock) {
        clock.time(Stage::Start, || {
            for &i in &self.starting {
                let start = &started[i as usize];
                // Never refused: the slot is the chain's and its run took the target.
                let _ = self.lanes.start(
                    start.slot.slot as usize,
                    &start.angles[..start.joints],
                    start.target,
                    start.threshold,
                );
            }
            self.starting.clear();
        });
        if budget > 0 {
            clock.time(Stage::Iterate, || self.lanes.iterate(budget));
        }
    }
}

struct Group {
    shape: Shape,
    shards: Vec<Shard>,
}

/// A run to start in its slot: what [`Lanes::start`] takes.
struct Start {
    slot: LaneSlot,
    target: Point,
    threshold: f64,
    joints: usize,
    angles: [f64; MAX_LANE_JOINTS],
}

/// What the lanes' passes read and write of a chain.
pub(in crate::plugin) type LanedChain = (&'static IkChain, &'static mut IkChainSolver);

/// Every group of chains in lanes, and what each tick hands to them.
#[derive(Resource, Default)]
pub(in crate::plugin) struct LaneShards {
    groups: Vec<Group>,
    slots: EntityHashMap<LaneSlot>,
    /// The runs started at this tick in the slots their chains hold, noted in parallel.
    starts: Parallel<Vec<Start>>,
    /// The groups of runs that fit the lanes but started on their own at this tick, one
    /// entry a run, noted in parallel.
    declined: Parallel<Vec<u32>>,
    /// Each group's runs started at the last tick, in lanes or on their own: what
    /// [`IkLaneMode::Auto`] chooses by at the next.
    counted: Vec<u32>,
    /// Chains whose runs started in lanes without a slot that fits (new chains, a new
    /// shape, new links): given one before the others start.
    homeless: Parallel<Vec<Entity>>,
    /// Lanes to halt: their chains' runs are solved elsewhere now.
    halted: Parallel<Vec<(Entity, LaneSlot)>>,
    /// Whether a lane runs at this tick.
    due: bool,
    /// Kept between ticks, so that their memory is reused.
    started: Vec<Start>,
    entities: Vec<Entity>,
}

impl LaneShards {
    /// What this tick's reads are told of the lanes under `lanes`.
    pub(in crate::plugin) fn gate(&self, lanes: &IkLanes) -> LaneGate<'_> {
        match lanes.mode {
            IkLaneMode::Off => LaneGate::Closed,
            IkLaneMode::On => LaneGate::Open,
            IkLaneMode::Auto => LaneGate::Auto {
                counted: &self.counted,
                crowd: lanes.crowd,
                declined: &self.declined,
            },
        }
    }

    /// The solve stage's first pass, for one awake chain: notes a run started in lanes for
    /// its slot to take; returns whether its run is in lanes, or was taken out of them and
    /// iterated (else the chain iterates on its own, and its lane, if it still ran, is
    /// halted). A run under way in lanes whose chain has a new budget goes on alone.
    pub(in crate::plugin) fn note(
        &self,
        entity: Entity,
        solver: &mut IkChainSolver,
        allowance: u32,
    ) -> bool {
        let budget = solver.budget;
        if solver.run.in_lanes()
            && solver.lane.moving
            && !solver.lane.start
            && let Some(slot) = solver.lane.slot
            && self.groups[slot.group as usize].shape.budget != budget
        {
            solver.lane.moving = false;
            self.halted.scope(|halted| halted.push((entity, slot)));
            leave_lanes(solver, allowance);
            return true;
        }
        if !solver.run.in_lanes() {
            if std::mem::take(&mut solver.lane.moving)
                && let Some(slot) = solver.lane.slot
            {
                self.halted.scope(|halted| halted.push((entity, slot)));
            }
            return false;
        }
        if std::mem::take(&mut solver.lane.start) {
            let (shape, threshold) = Shape::of(solver, budget);
            match solver.lane.slot.filter(|&s| self.holds(s, entity, &shape)) {
                Some(slot) if !solver.lane.reshaped => {
                    let mut angles = [0.0; MAX_LANE_JOINTS];
                    let joints = solver.solved.len();
                    angles[..joints].copy_from_slice(&solver.solved);
                    self.starts.scope(|starts| {
                        starts.push(Start {
                            slot,
                            target: solver.run.target(),
                            threshold,
                            joints,
                            angles,
                        });
                    });
                }
                _ => self.homeless.scope(|homeless| homeless.push(entity)),
            }
            solver.lane.moving = true;
        } else if solver.lane.moving
            && let Some(slot) = solver.lane.slot
        {
            // Under way: its shard runs on.
            let shard = &self.groups[slot.group as usize].shards[slot.shard as usize];
            if !shard.due.load(Ordering::Relaxed) {
                shard.due.store(true, Ordering::Relaxed);
            }
        }
        solver.lane.moving
    }

    /// Whether `slot` is `entity`'s, in the group of `shape`.
    fn holds(&self, slot: LaneSlot, entity: Entity, shape: &Shape) -> bool {
        self.groups.get(slot.group as usize).is_some_and(|g| {
            g.shape == *shape
                && g.shards
                    .get(slot.shard as usize)
                    .and_then(|s| s.owners.get(slot.slot as usize))
                    == Some(&entity)
        })
    }

    fn shard(&mut self, slot: LaneSlot) -> &mut Shard {
        &mut self.groups[slot.group as usize].shards[slot.shard as usize]
    }

    /// The solve stage's second pass: the noted runs start in their slots (homeless chains
    /// given slots first, through `chains`), and every shard with a chain due iterates up
    /// to its group's budget (no more than `allowance`), shards in parallel.
    pub(in crate::plugin) fn run(
        &mut self,
        allowance: u32,
        chains: &mut Query<LanedChain>,
        clock: &StageClock,
    ) {
        let starting = clock.span(Stage::Start);
        // This tick's count, in place of the last one's: the reads that chose by it are
        // done.
        let mut counted = std::mem::take(&mut self.counted);
        counted.clear();
        counted.resize(self.groups.len(), 0);
        for group in self.declined.drain() {
            if let Some(count) = counted.get_mut(group as usize) {
                *count += 1;
            }
        }
        for (entity, slot) in self.halted.drain() {
            if let Some(shard) = self
                .groups
                .get_mut(slot.group as usize)
                .and_then(|g| g.shards.get_mut(slot.shard as usize))
                && shard.owners.get(slot.slot as usize) == Some(&entity)
            {
                shard.lanes.halt(slot.slot as usize);
            }
        }
        let mut entities = std::mem::take(&mut self.entities);
        entities.clear();
        self.homeless.drain_into(&mut entities);
        for &entity in &entities {
            let Ok((_, mut solver)) = chains.get_mut(entity) else {
                continue;
            };
            let solver = &mut *solver;
            let budget = solver.budget;
            let (shape, threshold) = Shape::of(solver, budget);
            let Some(slot) = self.slot_for(entity, shape, solver) else {
                // No group takes it: its own run from the start.
                solver.lane.moving = false;
                leave_lanes(solver, allowance);
                continue;
            };
            solver.lane.slot = Some(slot);
            solver.lane.reshaped = false;
            counted.resize(self.groups.len(), 0);
            counted[slot.group as usize] += 1;
            let target = solver.run.target();
            let lanes = &mut self.shard(slot).lanes;
            let started = lanes
                .set_chain(slot.slot as usize, &solver.chain)
                .and_then(|()| lanes.start(slot.slot as usize, &solver.solved, target, threshold));
            if started.is_err() {
                // Never: the chain fits its group and its run took the target.
                solver.lane.moving = false;
                leave_lanes(solver, allowance);
                continue;
            }
            *self.shard(slot).due.get_mut() = true;
        }
        self.entities = entities;
        let mut started = std::mem::take(&mut self.started);
        started.clear();
        self.starts.drain_into(&mut started);
        // Each run is started by its shard's task, below.
        for (i, start) in started.iter().enumerate() {
            counted[start.slot.group as usize] += 1;
            let shard = self.shard(start.slot);
            *shard.due.get_mut() = true;
            shard.starting.push(i as u32);
        }
        self.counted = counted;
        drop(starting);
        let mut due = Vec::new();
        for group in &mut self.groups {
            let budget = group.shape.budget.min(allowance);
            for shard in &mut group.shards {
                if std::mem::take(shard.due.get_mut()) {
                    due.push((shard, budget));
                }
            }
        }
        self.due = due.iter().any(|&(_, budget)| budget > 0);
        let runs = &started;
        if let [(shard, budget)] = due.as_mut_slice() {
            shard.start_and_iterate(runs, *budget, clock);
        } else if !due.is_empty() {
            ComputeTaskPool::get().scope(|scope| {
                for (shard, budget) in due {
                    scope.spawn(async move { shard.start_and_iterate(runs, budget, clock) });
                }
            });
        }
        self.started = started;
    }

    /// Whether the last [`run`](Self::run) iterated a lane: a third pass has work.
    pub(in crate::plugin) fn ran(&self) -> bool {
        self.due
    }

    /// The solve stage's third pass, for one chain: a chain whose run is in lanes takes its
    /// lane's pose, status and figures; one whose lane asks for a search goes on alone for
    /// the rest of its budget.
    pub(in crate::plugin) fn take(&self, solver: &mut IkChainSolver, allowance: u32) {
        if !solver.lanes_ran() {
            return;
        }
        let Some(slot) = solver.lane.slot else {
            return;
        };
        let settings = frame_settings(&solver.settings, solver.scale, solver.joints.len());
        let IkChainSolver {
            run,
            chain: geometry,
            solved,
            ..
        } = solver;
        let lanes = &self.groups[slot.group as usize].shards[slot.shard as usize].lanes;
        let budget = solver.budget.min(allowance);
        let status = run.take_lanes(
            lanes,
            slot.slot as usize,
            geometry,
            solved,
            &settings,
            budget,
        );
        // Ended, or handed over to its own run.
        solver.lane.moving = status == LaneStatus::Moving;
    }

    /// The chain's slot in the group of `shape`: its own if it has one there, else a new
    /// one (any other it held freed). `None` if no group can take it.
    fn slot_for(
        &mut self,
        entity: Entity,
        shape: Shape,
        solver: &IkChainSolver,
    ) -> Option<LaneSlot> {
        let held = solver
            .lane
            .slot
            .or_else(|| self.slots.get(&entity).copied());
        if let Some(held) = held {
            if self.holds(held, entity, &shape) {
                return Some(held);
            }
            self.release(entity);
        }
        let group = match self.groups.iter().position(|g| g.shape == shape) {
            Some(group) => group,
            None => {
                // Refused settings leave the chain out of the lanes.
                Lanes::new(shape.joints, shape.settings).ok()?;
                self.groups.push(Group {
                    shape,
                    shards: Vec::new(),
                });
                self.groups.len() - 1
            }
        };
        let g = &mut self.groups[group];
        let shard = match g.shards.iter().position(|s| s.lanes.len() < SHARD) {
            Some(shard) => shard,
            None => {
                g.shards.push(Shard {
                    lanes: Lanes::new(shape.joints, shape.settings).ok()?,
                    owners: Vec::new(),
                    due: AtomicBool::new(false),
                    starting: Vec::new(),
                });
                g.shards.len() - 1
            }
        };
        let s = &mut g.shards[shard];
        let slot = s.lanes.insert(&solver.chain).ok()?;
        if s.owners.len() <= slot {
            s.owners.resize(slot + 1, Entity::PLACEHOLDER);
        }
        s.owners[slot] = entity;
        let slot = LaneSlot {
            group: group as u32,
            shard: shard as u32,
            slot: slot as u32,
        };
        self.slots.insert(entity, slot);
        Some(slot)
    }

    /// Frees the slot `entity` holds, if any.
    fn release(&mut self, entity: Entity) {
        let Some(slot) = self.slots.remove(&entity) else {
            return;
        };
        let shard = self.shard(slot);
        let at = slot.slot as usize;
        if shard.owners.get(at) == Some(&entity) {
            shard.owners[at] = Entity::PLACEHOLDER;
            let _ = shard.lanes.remove(at);
        }
    }
}

/// A run under way in lanes that cannot stay there: the chain's own run from its start,
/// iterated at once.
fn leave_lanes(solver: &mut IkChainSolver, allowance: u32) {
    let settings = frame_settings(&solver.settings, solver.scale, solver.joints.len());
    let IkChainSolver {
        run, chain, solved, ..
    } = solver;
    run.leave_lanes(chain, solved, &settings);
    iterate_chain(solver, allowance);
}

/// A chain's solver gone (despawned, removed): its slot is free.
pub(in crate::plugin) fn release_chain(
    event: On<Remove, IkChainSolver>,
    mut lanes: ResMut<LaneShards>,
) {
    lanes.release(event.event_target());
}

/// The lanes' shards, and a chain's slot freed when its solver goes.
pub(in crate::plugin) fn plugin(app: &mut App) {
    app.init_resource::<LaneShards>()
        .add_observer(release_chain);
}
