//! Crowds in lanes: chains of one shape (joint count and settings) held as structure of
//! arrays, [`BLOCK`] chains to a block, and the default method's iteration run on every lane
//! of a block at once in the widest vectors the CPU has, chosen at run time (`pulp`'s
//! dispatch: f64x8 on AVX-512, f64x4 on AVX2, f64x2 on SSE2 or NEON, one lane elsewhere).
//!
//! A lane runs what [`Run`](super::Run) runs for a chain of `LimitAware` with its limits on,
//! a full step and no bend, aim or posture: the same operations in the same order, so its
//! angles, iterations and status are the single-chain solver's, bit for bit (the sines and
//! cosines are the same polynomial kernels, lane by lane). Only the first attempt runs in
//! lanes: a lane whose attempt ends short where the run would restart from other poses says
//! so ([`LaneStatus::Search`]), and its chain is solved by a [`Run`](super::Run) from the
//! same start, whose larger state (restarts, best poses) only such chains need.

use pulp::{Arch, Simd, WithSimd};

use super::chain::{Chain, Point};
use super::run::{check_target, inner_reach};
use super::settings::{Method, SolverSettings};
use super::{EndReason, RunStatus};
use kernel::Kernel;
use vector::PAIR;

/// Chains a block holds: two AVX-512 registers of f64s, four of AVX2 (the kernel runs
/// two registers side by side).
pub const BLOCK: usize = 16;

/// The most joints a chain in lanes may have.
pub const MAX_LANE_JOINTS: usize = 16;

/// Where a lane's run stands.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LaneStatus {
    /// Still iterating.
    Moving,
    /// Ended as [`RunStatus`] says (`Reached` or `BestEffort`).
    Ended(RunStatus),
    /// Its first attempt ended short where a [`Run`](super::Run) would restart from other
    /// poses: solve it with one, from the start pose ([`Lanes::start_angles`]).
    Search,
    /// The slot holds no chain.
    Empty,
}

/// Where a lane's run stands, as [`Lanes::read`] gives it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LaneReport {
    /// Where the run stands.
    pub status: LaneStatus,
    /// Iterations the run has made.
    pub iterations: u32,
    /// The distance at the pose it stands at (its best pose's once ended).
    pub distance: f64,
    /// The smallest distance it has seen.
    pub best_distance: f64,
    /// The smallest distance its current attempt has seen.
    pub attempt_best: f64,
    /// For a lane handed over to the search ([`LaneStatus::Search`]) at the end of its
    /// first attempt, why that attempt ended: a [`Run`](super::Run) goes on from there,
    /// where it would restart. `None`: the run is to start again from its start pose.
    pub resume: Option<EndReason>,
    /// Whether the iteration that ended that attempt made a step (a step too small to go
    /// on), as the single-chain run's does; otherwise it only ended the attempt.
    pub stepped_last: bool,
}

/// Why a group cannot be made, or a chain put in one.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LaneError {
    /// Lanes run `LimitAware` with its limits on and full steps only.
    Settings,
    /// 1 to [`MAX_LANE_JOINTS`] joints.
    Joints,
    /// The chain has another joint count than the group's.
    Shape,
    /// The target lies beyond [`MAX_COORDINATE`](super::MAX_COORDINATE), or is NaN.
    Target,
    /// No chain in that slot.
    Slot,
}

// Lane status codes, as f64s so that the kernel selects them like any other value.
const MOVING: f64 = 0.0;
const REACHED: f64 = 1.0;
const STALLED: f64 = 2.0;
const CAPPED: f64 = 3.0;
const OUT_OF_REACH: f64 = 4.0;
const SEARCH: f64 = 5.0;
const EMPTY: f64 = 6.0;
/// Started: the kernel's next iteration sets the run up, then iterates.
const STARTING: f64 = 7.0;
/// As [`SEARCH`], at the end of its first attempt (stalled, or at the iteration cap): a
/// [`Run`](super::Run) can go on from there rather than from the start
/// ([`LaneReport::resume`]).
const RESTART_STALLED: f64 = 8.0;
const RESTART_CAPPED: f64 = 9.0;
/// As [`RESTART_STALLED`], stalled by a step too small: the iteration that ended the
/// attempt made that step.
const RESTART_STILL: f64 = 10.0;

/// One joint of a block's chains: its values in every lane.
#[derive(Clone, Copy, Debug)]
struct JointLanes {
    length: [f64; BLOCK],
    min: [f64; BLOCK],
    max: [f64; BLOCK],
    angle: [f64; BLOCK],
    /// The last accepted pose (a step that made things worse goes back to it).
    accepted: [f64; BLOCK],
    /// The best pose of the run.
    best: [f64; BLOCK],
    /// The pose the run started from.
    start: [f64; BLOCK],
    /// 1 where the joint is held at a limit (the active set), else 0.
    held: [f64; BLOCK],
}

impl JointLanes {
    const EMPTY: Self = Self {
        length: [0.0; BLOCK],
        min: [0.0; BLOCK],
        max: [0.0; BLOCK],
        angle: [0.0; BLOCK],
        accepted: [0.0; BLOCK],
        best: [0.0; BLOCK],
        start: [0.0; BLOCK],
        held: [0.0; BLOCK],
    };
}

/// What a block keeps of each lane's run beside its joints.
#[derive(Clone, Copy, Debug)]
struct RunLanes {
    status: [f64; BLOCK],
    base_x: [f64; BLOCK],
    base_y: [f64; BLOCK],
    target_x: [f64; BLOCK],
    target_y: [f64; BLOCK],
    threshold: [f64; BLOCK],
    reach: [f64; BLOCK],
    /// The nearest a target may be to the base and be reached (0 where the links fold).
    inner: [f64; BLOCK],
    out_of_reach: [f64; BLOCK],
    iterations: [f64; BLOCK],
    boost: [f64; BLOCK],
    /// The distance at the pose the run stands at, the accepted pose's, the best pose's.
    distance: [f64; BLOCK],
    accepted: [f64; BLOCK],
    best: [f64; BLOCK],
    /// The attempt's best, and the best at the stall window's start; iterations in it.
    attempt_best: [f64; BLOCK],
    window_best: [f64; BLOCK],
    window: [f64; BLOCK],
}

impl RunLanes {
    const EMPTY: Self = Self {
        status: [EMPTY; BLOCK],
        base_x: [0.0; BLOCK],
        base_y: [0.0; BLOCK],
        target_x: [0.0; BLOCK],
        target_y: [0.0; BLOCK],
        threshold: [0.0; BLOCK],
        reach: [0.0; BLOCK],
        inner: [0.0; BLOCK],
        out_of_reach: [0.0; BLOCK],
        iterations: [0.0; BLOCK],
        boost: [0.0; BLOCK],
        distance: [0.0; BLOCK],
        accepted: [0.0; BLOCK],
        best: [0.0; BLOCK],
        attempt_best: [0.0; BLOCK],
        window_best: [0.0; BLOCK],
        window: [0.0; BLOCK],
    };
}

/// [`BLOCK`] chains' runs, lane by lane.
#[derive(Clone, Debug)]
struct Block {
    runs: RunLanes,
    joints: Vec<JointLanes>,
}

macro_rules! copy_fields {
    ($dst:expr, $to:expr, $src:expr, $at:expr; $($field:ident),+) => {
        $( $dst.$field[$to] = $src.$field[$at]; )+
    };
}

// Every field of a lane's state, so that a gathered lane runs on exactly as it would have
// in its slot (the sizes checked below catch a field added and not copied).
macro_rules! copy_run_lane {
    ($dst:expr, $to:expr, $src:expr, $at:expr) => {
        copy_fields!($dst, $to, $src, $at; status, base_x, base_y, target_x, target_y,
            threshold, reach, inner, out_of_reach, iterations, boost, distance, accepted,
            best, attempt_best, window_best, window)
    };
}

macro_rules! copy_joint_lane {
    ($dst:expr, $to:expr, $src:expr, $at:expr) => {
        copy_fields!($dst, $to, $src, $at; length, min, max, angle, accepted, best, start, held)
    };
}

const _: () = assert!(std::mem::size_of::<RunLanes>() == 17 * BLOCK * 8);
const _: () = assert!(std::mem::size_of::<JointLanes>() == 8 * BLOCK * 8);

impl Block {
    /// Lane `to` takes lane `at` of `from`: its whole state.
    fn copy_lane(&mut self, to: usize, from: &Block, at: usize) {
        copy_run_lane!(self.runs, to, from.runs, at);
        for (joint, source) in self.joints.iter_mut().zip(&from.joints) {
            copy_joint_lane!(joint, to, source, at);
        }
    }

    /// Lane `to` takes lane `at`'s whole state.
    fn move_within(&mut self, to: usize, at: usize) {
        copy_run_lane!(self.runs, to, self.runs, at);
        for joint in &mut self.joints {
            copy_joint_lane!(joint, to, joint, at);
        }
    }
}

/// Whether a lane's run goes on at the next iteration.
fn moving(status: f64) -> bool {
    status == MOVING || status == STARTING
}

/// Which of a group's blocks a round runs.
#[derive(Clone, Copy)]
enum Blocks {
    Own,
    Spill,
}

/// Iterations of a call's first round, in place or gathered.
pub const FIRST_ROUND: u32 = 2;

/// The most iterations of a round: each round doubles the one before up to this, and the
/// lanes still moving are gathered (or closed up) between rounds, so that a group does
/// not run long for one slow lane.
const MAX_ROUND: u32 = 32;

/// What [`Lanes::gather`] found.
enum Gather {
    /// The moving lanes are in the spill.
    Gathered,
    /// Gathering would not halve the groups to run: they run in place.
    InPlace,
    /// No lane moves.
    Idle,
}

/// A group of chains of one shape in lanes: `n` joints each, one [`SolverSettings`] (a
/// chain's own threshold beside it). Each chain has a slot, `block * BLOCK + lane`.
#[derive(Clone, Debug)]
pub struct Lanes {
    n: usize,
    settings: SolverSettings,
    blocks: Vec<Block>,
    free: Vec<usize>,
    arch: Arch,
    /// Where the lanes still moving after a round are gathered, so that the groups the
    /// next rounds run are full; and each gathered lane's slot. Kept between calls, so
    /// that a tick allocates nothing.
    spill: Vec<Block>,
    home: Vec<usize>,
    ran: u64,
}

impl Lanes {
    /// An empty group for chains of `n` joints solved with `settings`.
    pub fn new(n: usize, settings: SolverSettings) -> Result<Self, LaneError> {
        if settings.method != Method::LimitAware
            || !settings.constraints
            || settings.step_fraction < 1.0
        {
            return Err(LaneError::Settings);
        }
        if n == 0 || n > MAX_LANE_JOINTS {
            return Err(LaneError::Joints);
        }
        Ok(Self {
            n,
            settings,
            blocks: Vec::new(),
            free: Vec::new(),
            arch: Arch::new(),
            spill: Vec::new(),
            home: Vec::new(),
            ran: 0,
        })
    }

    /// Joints a chain of this group has.
    pub fn joints(&self) -> usize {
        self.n
    }

    /// Slots in use.
    pub fn len(&self) -> usize {
        self.blocks.len() * BLOCK - self.free.len()
    }

    /// Whether no chain is in the group.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Bytes the group holds for each slot (its blocks' memory over their lanes).
    pub fn bytes_per_slot() -> usize {
        std::mem::size_of::<RunLanes>() / BLOCK
    }

    /// Bytes a chain of `n` joints takes in lanes.
    pub fn bytes_per_chain(n: usize) -> usize {
        (std::mem::size_of::<RunLanes>() + n * std::mem::size_of::<JointLanes>()) / BLOCK
    }

    /// Puts `chain` in a free slot (a new block if none is free), at rest with no run;
    /// returns its slot.
    pub fn insert(&mut self, chain: &Chain) -> Result<usize, LaneError> {
        if chain.len() != self.n {
            return Err(LaneError::Shape);
        }
        let slot = match self.free.pop() {
            Some(slot) => slot,
            None => {
                let block = self.blocks.len();
                self.blocks.push(Block {
                    runs: RunLanes::EMPTY,
                    joints: vec![JointLanes::EMPTY; self.n],
                });
                // Lowest slot first, so that a group fills its blocks in order.
                self.free
                    .extend((block * BLOCK + 1..(block + 1) * BLOCK).rev());
                block * BLOCK
            }
        };
        self.set_chain(slot, chain)?;
        Ok(slot)
    }

    /// Takes the chain out of `slot` (its slot is reused).
    pub fn remove(&mut self, slot: usize) -> Result<(), LaneError> {
        let (b, k) = self.at(slot)?;
        self.blocks[b].runs.status[k] = EMPTY;
        self.free.push(slot);
        Ok(())
    }

    fn at(&self, slot: usize) -> Result<(usize, usize), LaneError> {
        let (b, k) = (slot / BLOCK, slot % BLOCK);
        match self.blocks.get(b) {
            Some(block) if block.runs.status[k] != EMPTY => Ok((b, k)),
            _ => Err(LaneError::Slot),
        }
    }

    fn at_any(&self, slot: usize) -> Result<(usize, usize), LaneError> {
        let (b, k) = (slot / BLOCK, slot % BLOCK);
        if b < self.blocks.len() {
            Ok((b, k))
        } else {
            Err(LaneError::Slot)
        }
    }

    /// The chain in `slot` takes `chain`'s base, links and limits.
    pub fn set_chain(&mut self, slot: usize, chain: &Chain) -> Result<(), LaneError> {
        if chain.len() != self.n {
            return Err(LaneError::Shape);
        }
        let (b, k) = self.at_any(slot)?;
        let block = &mut self.blocks[b];
        block.runs.base_x[k] = chain.base.x;
        block.runs.base_y[k] = chain.base.y;
        let reach = chain.reach();
        block.runs.reach[k] = reach;
        block.runs.inner[k] = inner_reach(chain, reach);
        if block.runs.status[k] == EMPTY {
            block.runs.status[k] = REACHED;
        }
        for (joint, link) in block.joints.iter_mut().zip(&chain.links) {
            joint.length[k] = link.length;
            joint.min[k] = link.limits.min;
            joint.max[k] = link.limits.max;
        }
        Ok(())
    }

    /// A new run for the chain in `slot` from `angles` towards `target` (its frame's
    /// point), met within `threshold`: the run [`Run::start`](super::Solve::start) starts.
    /// Only the lane's inputs are written here; the next [`iterate`](Self::iterate) sets
    /// the run up in lanes (its error at the start, its bound out of reach) and iterates
    /// it, so that a run already met there ends `Reached` with no iteration, as a `Run`'s.
    pub fn start(
        &mut self,
        slot: usize,
        angles: &[f64],
        target: Point,
        threshold: f64,
    ) -> Result<(), LaneError> {
        let (b, k) = self.retarget_at(slot, target, threshold)?;
        for (joint, &a) in self.blocks[b].joints.iter_mut().zip(angles) {
            joint.angle[k] = a;
        }
        Ok(())
    }

    /// A new run for the chain in `slot` from where it stands: [`start`](Self::start) from
    /// its own angles.
    pub fn retarget(
        &mut self,
        slot: usize,
        target: Point,
        threshold: f64,
    ) -> Result<(), LaneError> {
        self.retarget_at(slot, target, threshold).map(|_| ())
    }

    fn retarget_at(
        &mut self,
        slot: usize,
        target: Point,
        threshold: f64,
    ) -> Result<(usize, usize), LaneError> {
        check_target(target).map_err(|_| LaneError::Target)?;
        let (b, k) = self.at(slot)?;
        let runs = &mut self.blocks[b].runs;
        runs.target_x[k] = target.x;
        runs.target_y[k] = target.y;
        runs.threshold[k] = threshold;
        runs.status[k] = STARTING;
        Ok((b, k))
    }

    /// Where the run in `slot` stands.
    pub fn status(&self, slot: usize) -> LaneStatus {
        let Ok((b, k)) = self.at(slot) else {
            return LaneStatus::Empty;
        };
        match self.blocks[b].runs.status[k] {
            MOVING | STARTING => LaneStatus::Moving,
            REACHED => LaneStatus::Ended(RunStatus::Reached),
            STALLED => LaneStatus::Ended(RunStatus::BestEffort(EndReason::Stalled)),
            CAPPED => LaneStatus::Ended(RunStatus::BestEffort(EndReason::IterationCap)),
            OUT_OF_REACH => LaneStatus::Ended(RunStatus::BestEffort(EndReason::OutOfReach)),
            SEARCH | RESTART_STALLED | RESTART_CAPPED | RESTART_STILL => LaneStatus::Search,
            _ => LaneStatus::Empty,
        }
    }

    /// Iterations the run in `slot` has made.
    pub fn iterations(&self, slot: usize) -> u32 {
        self.at(slot)
            .map_or(0, |(b, k)| self.blocks[b].runs.iterations[k] as u32)
    }

    /// The distance at the pose the run in `slot` stands at (the best pose once ended).
    pub fn distance(&self, slot: usize) -> f64 {
        self.at(slot)
            .map_or(f64::NAN, |(b, k)| self.blocks[b].runs.distance[k])
    }

    /// The angles of the chain in `slot`, root first, into `out`.
    pub fn angles(&self, slot: usize, out: &mut [f64]) {
        if let Ok((b, k)) = self.at(slot) {
            for (o, joint) in out.iter_mut().zip(&self.blocks[b].joints) {
                *o = joint.angle[k];
            }
        }
    }

    /// The angles the run in `slot` started from, into `out`.
    pub fn start_angles(&self, slot: usize, out: &mut [f64]) {
        if let Ok((b, k)) = self.at(slot) {
            for (o, joint) in out.iter_mut().zip(&self.blocks[b].joints) {
                *o = joint.start[k];
            }
        }
    }

    /// Where the run in `slot` stands: its angles into `angles` and its best pose into
    /// `best` (root first), its status, iterations and distances returned.
    pub fn read(&self, slot: usize, angles: &mut [f64], best: &mut [f64]) -> LaneReport {
        let status = self.status(slot);
        let Ok((b, k)) = self.at(slot) else {
            return LaneReport {
                status,
                iterations: 0,
                distance: f64::NAN,
                best_distance: f64::NAN,
                attempt_best: f64::NAN,
                resume: None,
                stepped_last: false,
            };
        };
        let block = &self.blocks[b];
        for ((a, o), joint) in angles.iter_mut().zip(best.iter_mut()).zip(&block.joints) {
            *a = joint.angle[k];
            *o = joint.best[k];
        }
        let code = block.runs.status[k];
        LaneReport {
            status,
            iterations: block.runs.iterations[k] as u32,
            distance: block.runs.distance[k],
            best_distance: block.runs.best[k],
            attempt_best: block.runs.attempt_best[k],
            resume: if code == RESTART_STALLED || code == RESTART_STILL {
                Some(EndReason::Stalled)
            } else if code == RESTART_CAPPED {
                Some(EndReason::IterationCap)
            } else {
                None
            },
            stepped_last: code == RESTART_STILL,
        }
    }

    /// Ends the run in `slot` where it stands, as if it had reached: the kernel leaves it
    /// alone until its next start (its chain is solved elsewhere now).
    pub fn halt(&mut self, slot: usize) {
        if let Ok((b, k)) = self.at(slot) {
            self.blocks[b].runs.status[k] = REACHED;
        }
    }

    /// The chain in `slot` takes `angles` and `status` from a run solved elsewhere (a
    /// search's end), with that run's `iterations` and `distance`.
    pub fn set_result(
        &mut self,
        slot: usize,
        angles: &[f64],
        status: RunStatus,
        iterations: u32,
        distance: f64,
    ) -> Result<(), LaneError> {
        let (b, k) = self.at(slot)?;
        let block = &mut self.blocks[b];
        for (joint, &a) in block.joints.iter_mut().zip(angles) {
            joint.angle[k] = a;
        }
        block.runs.status[k] = match status {
            RunStatus::Moving => MOVING,
            RunStatus::Reached => REACHED,
            RunStatus::BestEffort(EndReason::Stalled) => STALLED,
            RunStatus::BestEffort(EndReason::IterationCap) => CAPPED,
            RunStatus::BestEffort(EndReason::OutOfReach) => OUT_OF_REACH,
        };
        block.runs.iterations[k] = f64::from(iterations);
        block.runs.distance[k] = distance;
        Ok(())
    }

    /// Runs every moving lane on, up to `budget` iterations each (fewer where a run ends).
    ///
    /// A group of lanes runs as long as its longest run, so the iterations go in rounds
    /// ([`FIRST_ROUND`], doubling, to a cap), and the lanes still moving are gathered into
    /// full groups (their state copied, then copied back) as soon as that halves the
    /// groups to run, and closed up between later rounds.
    pub fn iterate(&mut self, budget: u32) {
        self.iterate_with(budget, true);
    }

    /// As [`iterate`](Self::iterate), one lane at a time without vectors: the kernel's own
    /// reference, for tests and the benchmark.
    pub fn iterate_scalar(&mut self, budget: u32) {
        self.iterate_with(budget, false);
    }

    fn iterate_with(&mut self, budget: u32, vectors: bool) {
        let group = if vectors { Self::group_lanes() } else { PAIR };
        let mut left = budget;
        let mut round = FIRST_ROUND;
        // In place, round by round, while most lanes move; the lanes still moving gathered
        // as soon as that halves the groups to run (at once, where most of the group is at
        // rest), then run in the spill, closed up between rounds.
        let mut which = Blocks::Own;
        while left > 0 {
            match which {
                Blocks::Own => match self.gather(group) {
                    Gather::Gathered => which = Blocks::Spill,
                    Gather::Idle => return,
                    Gather::InPlace => {}
                },
                Blocks::Spill if self.home.is_empty() => break,
                Blocks::Spill => {}
            }
            let this = round.min(left);
            self.run(which, this, vectors);
            left -= this;
            round = round.saturating_mul(2).min(MAX_ROUND);
            if left > 0 && matches!(which, Blocks::Spill) {
                self.compact_spill();
            }
        }
        if matches!(which, Blocks::Spill) {
            self.scatter_all();
        }
    }

    /// Up to `budget` iterations of every moving lane of `which` blocks.
    fn run(&mut self, which: Blocks, budget: u32, vectors: bool) {
        let arch = self.arch;
        let (n, settings) = (self.n, self.settings);
        let blocks = match which {
            Blocks::Own => &mut self.blocks,
            Blocks::Spill => &mut self.spill,
        };
        let mut ran = 0;
        for block in blocks {
            let kernel = Kernel {
                block,
                n,
                settings: &settings,
                budget,
            };
            ran += if vectors {
                arch.dispatch(kernel)
            } else {
                kernel.with_simd(pulp::Scalar::new())
            };
        }
        self.ran += ran;
    }

    /// Lane-iterations the kernel has run since the group was made: each iteration a
    /// group of lanes ran, times its lanes, whether each lane moved or waited. The
    /// chain-iterations made over these are the lanes' use.
    pub fn lane_iterations(&self) -> u64 {
        self.ran
    }

    /// Gathers the moving lanes of the group's own blocks into the spill, where that at
    /// least halves the groups (of `group` lanes) to run: the lanes copied there and back
    /// cost less than the groups they spare, and the spill, kept between calls, stays
    /// within half the group's blocks.
    fn gather(&mut self, group: usize) -> Gather {
        let (mut count, mut groups) = (0, 0);
        for block in &self.blocks {
            for lanes in block.runs.status.chunks(group) {
                let m = lanes.iter().filter(|&&s| moving(s)).count();
                count += m;
                groups += usize::from(m > 0);
            }
        }
        if count == 0 {
            return Gather::Idle;
        }
        if 2 * count.div_ceil(group) > groups {
            return Gather::InPlace;
        }
        self.home.clear();
        let mut at = 0;
        for (b, block) in self.blocks.iter().enumerate() {
            for k in (0..BLOCK).filter(|&k| moving(block.runs.status[k])) {
                if at / BLOCK == self.spill.len() {
                    self.spill.push(Block {
                        runs: RunLanes::EMPTY,
                        joints: vec![JointLanes::EMPTY; self.n],
                    });
                }
                self.spill[at / BLOCK].copy_lane(at % BLOCK, block, k);
                self.home.push(b * BLOCK + k);
                at += 1;
            }
        }
        self.close_spill(at);
        Gather::Gathered
    }

    /// The spill's lanes that ended go home; the moving ones close up at its front.
    fn compact_spill(&mut self) {
        let mut at = 0;
        for i in 0..self.home.len() {
            let (b, k) = (i / BLOCK, i % BLOCK);
            let home = self.home[i];
            if !moving(self.spill[b].runs.status[k]) {
                self.blocks[home / BLOCK].copy_lane(home % BLOCK, &self.spill[b], k);
                continue;
            }
            if at != i {
                let (to, to_k) = (at / BLOCK, at % BLOCK);
                if to == b {
                    self.spill[b].move_within(to_k, k);
                } else {
                    let (low, high) = self.spill.split_at_mut(b);
                    low[to].copy_lane(to_k, &high[0], k);
                }
                self.home[at] = home;
            }
            at += 1;
        }
        self.home.truncate(at);
        self.close_spill(at);
    }

    /// The spill holds `count` lanes: the rest of its last block empty, no block beyond.
    fn close_spill(&mut self, count: usize) {
        let blocks = count.div_ceil(BLOCK);
        // Blocks beyond are kept, emptied, for the next tick's gathering.
        for block in &mut self.spill[blocks..] {
            block.runs.status = [EMPTY; BLOCK];
        }
        if let Some(last) = blocks.checked_sub(1) {
            for k in count - last * BLOCK..BLOCK {
                self.spill[last].runs.status[k] = EMPTY;
            }
        }
    }

    /// Every gathered lane back to its slot.
    fn scatter_all(&mut self) {
        for (i, &home) in self.home.iter().enumerate() {
            let (hb, hk) = (home / BLOCK, home % BLOCK);
            self.blocks[hb].copy_lane(hk, &self.spill[i / BLOCK], i % BLOCK);
        }
        self.home.clear();
    }

    /// Lanes the kernel runs in lockstep on this CPU: a group iterates while any of its
    /// lanes moves (slots `g * group_lanes()` on).
    pub fn group_lanes() -> usize {
        Self::instructions().1 * PAIR
    }

    /// Which instructions [`iterate`](Self::iterate) runs on this CPU, and its f64 lanes.
    pub fn instructions() -> (&'static str, usize) {
        struct Which;
        impl WithSimd for Which {
            type Output = usize;
            fn with_simd<S: Simd>(self, _: S) -> usize {
                S::F64_LANES
            }
        }
        let lanes = Arch::new().dispatch(Which);
        let name = match lanes {
            8 => "AVX-512 (f64x8)",
            4 => "AVX2 (f64x4)",
            2 => "SSE2/NEON (f64x2)",
            _ => "scalar",
        };
        (name, lanes)
    }
}

mod kernel;
mod vector;

#[cfg(test)]
mod tests;
