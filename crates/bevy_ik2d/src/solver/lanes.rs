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

use super::angle::{heading, nearest_turn};
use super::chain::{Chain, KERNEL_RANGE, Point};
use super::run::{OPTIMAL_SHARE, out_of_reach};
use super::settings::{
    MAX_BOOST, MAX_JOINT_STEP, MAX_TASK_STEP, MIN_BOOST, Method, SINGULAR_REGION,
    STALL_IMPROVEMENT, STILL_MOTION, SolverSettings,
};
use super::{EndReason, MAX_COORDINATE, RunStatus};

/// Each joint's Jacobian column (or pivot) in a vector of lanes, x and y.
type Columns<S> = [(<S as Simd>::f64s, <S as Simd>::f64s); MAX_LANE_JOINTS];

/// Each joint's value in a vector of lanes.
type Values<S> = [<S as Simd>::f64s; MAX_LANE_JOINTS];

/// Chains a block holds: one AVX-512 register of f64s, two of AVX2.
pub const BLOCK: usize = 8;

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

/// Why a group cannot be made, or a chain put in one.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LaneError {
    /// Lanes run `LimitAware` with its limits on and full steps only.
    Settings,
    /// 1 to [`MAX_LANE_JOINTS`] joints.
    Joints,
    /// The chain has another joint count than the group's.
    Shape,
    /// The target lies beyond [`MAX_COORDINATE`], or is NaN.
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

/// A group of chains of one shape in lanes: `n` joints each, one [`SolverSettings`] (a
/// chain's own threshold beside it). Each chain has a slot, `block * BLOCK + lane`.
#[derive(Clone, Debug)]
pub struct Lanes {
    n: usize,
    settings: SolverSettings,
    blocks: Vec<Block>,
    free: Vec<usize>,
    arch: Arch,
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
        block.runs.reach[k] = chain.reach();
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
    /// point), met within `threshold`: as [`Run::start`](super::Solve::start) starts one.
    /// Its first iteration is the next [`iterate`](Self::iterate)'s.
    pub fn start(
        &mut self,
        slot: usize,
        chain: &Chain,
        angles: &[f64],
        target: Point,
        threshold: f64,
    ) -> Result<(), LaneError> {
        if !(target.x.abs() <= MAX_COORDINATE && target.y.abs() <= MAX_COORDINATE) {
            return Err(LaneError::Target);
        }
        let (b, k) = self.at(slot)?;
        let n = self.n;
        let block = &mut self.blocks[b];
        let runs = &mut block.runs;
        runs.target_x[k] = target.x;
        runs.target_y[k] = target.y;
        runs.threshold[k] = threshold;
        runs.out_of_reach[k] = out_of_reach(chain, target);
        runs.iterations[k] = 0.0;
        runs.boost[k] = 0.0;
        runs.accepted[k] = f64::INFINITY;
        runs.window[k] = 0.0;
        for (joint, &a) in block.joints.iter_mut().zip(&angles[..n]) {
            joint.angle[k] = a;
            joint.start[k] = a;
            joint.best[k] = a;
            joint.held[k] = 0.0;
        }
        // The start's own error, from the same kinematics the kernel uses.
        let tip = chain.tip(angles);
        let distance = tip.distance(target);
        runs.distance[k] = distance;
        runs.best[k] = distance;
        runs.attempt_best[k] = distance;
        runs.window_best[k] = distance;
        runs.status[k] = if distance <= threshold {
            REACHED
        } else {
            MOVING
        };
        Ok(())
    }

    /// Where the run in `slot` stands.
    pub fn status(&self, slot: usize) -> LaneStatus {
        let Ok((b, k)) = self.at(slot) else {
            return LaneStatus::Empty;
        };
        match self.blocks[b].runs.status[k] {
            MOVING => LaneStatus::Moving,
            REACHED => LaneStatus::Ended(RunStatus::Reached),
            STALLED => LaneStatus::Ended(RunStatus::BestEffort(EndReason::Stalled)),
            CAPPED => LaneStatus::Ended(RunStatus::BestEffort(EndReason::IterationCap)),
            OUT_OF_REACH => LaneStatus::Ended(RunStatus::BestEffort(EndReason::OutOfReach)),
            SEARCH => LaneStatus::Search,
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
    pub fn iterate(&mut self, budget: u32) {
        let arch = self.arch;
        let (n, settings) = (self.n, self.settings);
        for block in &mut self.blocks {
            arch.dispatch(Kernel {
                block,
                n,
                settings: &settings,
                budget,
            });
        }
    }

    /// As [`iterate`](Self::iterate), one lane at a time without vectors: the kernel's own
    /// reference, for tests and the benchmark.
    pub fn iterate_scalar(&mut self, budget: u32) {
        let (n, settings) = (self.n, self.settings);
        for block in &mut self.blocks {
            Kernel {
                block,
                n,
                settings: &settings,
                budget,
            }
            .with_simd(pulp::Scalar::new());
        }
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

/// One block's iterations, for the instruction set `pulp` chose.
struct Kernel<'a> {
    block: &'a mut Block,
    n: usize,
    settings: &'a SolverSettings,
    budget: u32,
}

impl WithSimd for Kernel<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: Simd>(self, simd: S) -> Self::Output {
        let width = S::F64_LANES;
        debug_assert!(BLOCK.is_multiple_of(width));
        for chunk in 0..BLOCK / width {
            iterate_chunk(simd, self.block, self.n, self.settings, self.budget, chunk);
        }
    }
}

/// A vector of the lanes of `chunk` in `values`.
#[inline(always)]
fn ld<S: Simd>(values: &[f64; BLOCK], chunk: usize) -> S::f64s {
    let w = S::F64_LANES;
    S::as_simd_f64s(&values[chunk * w..chunk * w + w]).0[0]
}

/// Stores `v` in the lanes of `chunk` of `values`.
#[inline(always)]
fn st<S: Simd>(values: &mut [f64; BLOCK], chunk: usize, v: S::f64s) {
    let w = S::F64_LANES;
    S::as_mut_simd_f64s(&mut values[chunk * w..chunk * w + w]).0[0] = v;
}

/// Stores `v` in the lanes of `chunk` of `values` where `mask` is set.
#[inline(always)]
fn st_where<S: Simd>(simd: S, values: &mut [f64; BLOCK], chunk: usize, mask: S::m64s, v: S::f64s) {
    let old = ld::<S>(values, chunk);
    st::<S>(values, chunk, select(simd, mask, v, old));
}

// pulp's provided `select_f64s`, `abs_f64s` and `neg_f64s` are only `#[inline]`: called
// out of line they leave the instruction set the dispatch chose and pass every vector
// through memory. These are the same bit operations, always inlined.

/// `if_true` where `mask` is set, else `if_false`.
#[inline(always)]
fn select<S: Simd>(simd: S, mask: S::m64s, if_true: S::f64s, if_false: S::f64s) -> S::f64s {
    simd.transmute_f64s_u64s(simd.select_u64s(
        mask,
        simd.transmute_u64s_f64s(if_true),
        simd.transmute_u64s_f64s(if_false),
    ))
}

/// |v|: the sign bit cleared.
#[inline(always)]
fn abs<S: Simd>(simd: S, v: S::f64s) -> S::f64s {
    let magnitude = simd.splat_u64s(!(1u64 << 63));
    simd.transmute_f64s_u64s(simd.and_u64s(simd.transmute_u64s_f64s(v), magnitude))
}

/// −v: the sign bit flipped.
#[inline(always)]
fn negate<S: Simd>(simd: S, v: S::f64s) -> S::f64s {
    let sign = simd.splat_u64s(1u64 << 63);
    simd.transmute_f64s_u64s(simd.xor_u64s(simd.transmute_u64s_f64s(v), sign))
}

#[inline(always)]
fn any<S: Simd>(simd: S, mask: S::m64s) -> bool {
    simd.first_true_m64s(mask) < S::F64_LANES
}

/// sin and cos of every lane: [`sin_cos_kernel`]'s operations lane by lane (the same
/// reduction, polynomials and quadrant swaps), so each lane's result is the scalar's.
#[inline(always)]
fn sin_cos<S: Simd>(simd: S, x: S::f64s) -> (S::f64s, S::f64s) {
    use super::chain::kernel_constants::{C, PIO2_1, PIO2_2, PIO2_3, S as SC, SHIFTER};
    let k = |v: f64| simd.splat_f64s(v);
    let (add, sub, mul) = (
        |a, b| simd.add_f64s(a, b),
        |a, b| simd.sub_f64s(a, b),
        |a, b| simd.mul_f64s(a, b),
    );
    let shifted = add(mul(x, k(std::f64::consts::FRAC_2_PI)), k(SHIFTER));
    let q = sub(shifted, k(SHIFTER));
    let quadrant = simd.transmute_u64s_f64s(shifted);
    let r = sub(
        sub(sub(x, mul(q, k(PIO2_1))), mul(q, k(PIO2_2))),
        mul(q, k(PIO2_3)),
    );
    let z = mul(r, r);
    let sin = add(r, mul(mul(r, z), poly(simd, z, &SC)));
    let cos = add(
        sub(k(1.0), mul(k(0.5), z)),
        mul(mul(z, z), poly(simd, z, &C)),
    );
    let one = simd.splat_u64s(1);
    let two = simd.splat_u64s(2);
    let swap = simd.equal_u64s(simd.and_u64s(quadrant, one), one);
    let s = select(simd, swap, cos, sin);
    let c = select(simd, swap, sin, cos);
    let negate_s = simd.equal_u64s(simd.and_u64s(quadrant, two), two);
    let negate_c = simd.equal_u64s(simd.and_u64s(simd.add_u64s(quadrant, one), two), two);
    (
        select(simd, negate_s, negate(simd, s), s),
        select(simd, negate_c, negate(simd, c), c),
    )
}

/// c₀ + z(c₁ + z(c₂ + z(c₃ + z(c₄ + z c₅)))), in that order.
#[inline(always)]
fn poly<S: Simd>(simd: S, z: S::f64s, c: &[f64; 6]) -> S::f64s {
    let k = |v: f64| simd.splat_f64s(v);
    let mut p = simd.mul_f64s(z, k(c[5]));
    for &coefficient in c[1..5].iter().rev() {
        p = simd.mul_f64s(z, simd.add_f64s(k(coefficient), p));
    }
    simd.add_f64s(k(c[0]), p)
}

/// The kinematics at the lanes' angles: each joint's pivot and Jacobian column, and the
/// tip. Where a heading is beyond the kernels' range (or NaN), `far` is set for its lane.
#[inline(always)]
fn kinematics<S: Simd>(
    simd: S,
    block: &Block,
    n: usize,
    chunk: usize,
    columns: &mut Columns<S>,
) -> (S::f64s, S::f64s, S::m64s) {
    let mut heading = simd.splat_f64s(0.0);
    let mut px = ld::<S>(&block.runs.base_x, chunk);
    let mut py = ld::<S>(&block.runs.base_y, chunk);
    let range = simd.splat_f64s(KERNEL_RANGE);
    let mut inside = simd.equal_f64s(heading, heading);
    for (joint, column) in block.joints.iter().zip(columns.iter_mut()).take(n) {
        heading = simd.add_f64s(heading, ld::<S>(&joint.angle, chunk));
        inside = simd.and_m64s(inside, simd.less_than_f64s(abs(simd, heading), range));
        let (sin, cos) = sin_cos(simd, heading);
        *column = (px, py);
        let length = ld::<S>(&joint.length, chunk);
        px = simd.add_f64s(px, simd.mul_f64s(negate(simd, sin), length));
        py = simd.add_f64s(py, simd.mul_f64s(cos, length));
    }
    // Each column (0, 0, 1) × (tip − pivot).
    for column in columns.iter_mut().take(n) {
        let (x, y) = *column;
        let (rx, ry) = (simd.sub_f64s(px, x), simd.sub_f64s(py, y));
        *column = (negate(simd, ry), rx);
    }
    (px, py, simd.not_m64s(inside))
}

/// Up to `budget` iterations of the lanes of `chunk`: [`Run`](super::Run)'s iteration for
/// `LimitAware` (limits on, full steps, no goals beside the position), lane by lane.
#[inline(always)]
fn iterate_chunk<S: Simd>(
    simd: S,
    block: &mut Block,
    n: usize,
    settings: &SolverSettings,
    budget: u32,
    chunk: usize,
) {
    let k = |v: f64| simd.splat_f64s(v);
    let zero = k(0.0);
    let mut columns = [(zero, zero); MAX_LANE_JOINTS];
    let mut deltas = [zero; MAX_LANE_JOINTS];
    for _ in 0..budget {
        let status = ld::<S>(&block.runs.status, chunk);
        let mut active = simd.equal_f64s(status, k(MOVING));
        if !any(simd, active) {
            return;
        }
        let (mut tip_x, mut tip_y, far) = kinematics(simd, block, n, chunk, &mut columns);
        // A lane beyond the polynomial kernels' range is the single-chain solver's to run.
        if any(simd, simd.and_m64s(active, far)) {
            let hand_over = simd.and_m64s(active, far);
            st_where(simd, &mut block.runs.status, chunk, hand_over, k(SEARCH));
            active = simd.and_m64s(active, simd.not_m64s(far));
        }
        let runs = &mut block.runs;
        let (target_x, target_y) = (
            ld::<S>(&runs.target_x, chunk),
            ld::<S>(&runs.target_y, chunk),
        );
        let threshold = ld::<S>(&runs.threshold, chunk);
        let dx = simd.sub_f64s(tip_x, target_x);
        let dy = simd.sub_f64s(tip_y, target_y);
        let score = simd.sqrt_f64s(simd.add_f64s(simd.mul_f64s(dx, dx), simd.mul_f64s(dy, dy)));
        st_where(simd, &mut runs.distance, chunk, active, score);
        // The best pose so far.
        let better = simd.and_m64s(
            active,
            simd.less_than_f64s(score, ld::<S>(&runs.best, chunk)),
        );
        if any(simd, better) {
            st_where(simd, &mut runs.best, chunk, better, score);
            for joint in block.joints.iter_mut().take(n) {
                let angle = ld::<S>(&joint.angle, chunk);
                st_where(simd, &mut joint.best, chunk, better, angle);
            }
        }
        let runs = &mut block.runs;
        let attempt_best = ld::<S>(&runs.attempt_best, chunk);
        let attempt_best = select(
            simd,
            simd.less_than_f64s(score, attempt_best),
            score,
            attempt_best,
        );
        st_where(simd, &mut runs.attempt_best, chunk, active, attempt_best);
        // Met: reached.
        let met = simd.and_m64s(active, simd.less_than_or_equal_f64s(score, threshold));
        st_where(simd, &mut runs.status, chunk, met, k(REACHED));
        let mut going = simd.and_m64s(active, simd.not_m64s(met));
        // Out of reach and as near as any pose gets: done, at the best pose.
        let reach = ld::<S>(&runs.reach, chunk);
        let oor = ld::<S>(&runs.out_of_reach, chunk);
        if settings.stall_window > 0 {
            let optimal = simd.and_m64s(
                simd.greater_than_f64s(oor, threshold),
                simd.less_than_or_equal_f64s(
                    simd.sub_f64s(score, oor),
                    simd.mul_f64s(k(OPTIMAL_SHARE), simd.add_f64s(reach, oor)),
                ),
            );
            let end = simd.and_m64s(going, optimal);
            if any(simd, end) {
                end_lanes(simd, block, n, chunk, end, OUT_OF_REACH);
                going = simd.and_m64s(going, simd.not_m64s(end));
            }
        }
        let runs = &mut block.runs;
        let give_up = if settings.restarts > 0 {
            SEARCH
        } else {
            f64::NAN
        };
        let iterations = ld::<S>(&runs.iterations, chunk);
        let capped = simd.and_m64s(
            going,
            simd.greater_than_or_equal_f64s(iterations, k(f64::from(settings.max_iterations))),
        );
        if any(simd, capped) {
            over(simd, block, n, chunk, capped, give_up, CAPPED);
            going = simd.and_m64s(going, simd.not_m64s(capped));
        }
        // Levenberg–Marquardt: a step that made things worse is undone, and the next from
        // the accepted pose more damped; else the pose is accepted and the damping eased.
        let runs = &mut block.runs;
        let reach2 = simd.mul_f64s(reach, reach);
        let min_boost = simd.mul_f64s(k(MIN_BOOST), reach2);
        let boost = ld::<S>(&runs.boost, chunk);
        let worse = simd.and_m64s(
            going,
            simd.greater_than_f64s(score, ld::<S>(&runs.accepted, chunk)),
        );
        let kept = simd.and_m64s(going, simd.not_m64s(worse));
        // (boost · 10).max(MIN_BOOST · reach²), as `f64::max` for these finite values.
        let tenfold = simd.mul_f64s(boost, k(10.0));
        let raised = select(
            simd,
            simd.less_than_f64s(tenfold, min_boost),
            min_boost,
            tenfold,
        );
        let eased = select(
            simd,
            simd.greater_than_f64s(boost, min_boost),
            simd.div_f64s(boost, k(3.0)),
            zero,
        );
        st_where(simd, &mut runs.boost, chunk, worse, raised);
        st_where(simd, &mut runs.boost, chunk, kept, eased);
        st_where(simd, &mut runs.accepted, chunk, kept, score);
        if any(simd, worse) {
            let accepted_distance = ld::<S>(&runs.accepted, chunk);
            st_where(simd, &mut runs.distance, chunk, worse, accepted_distance);
            for joint in block.joints.iter_mut().take(n) {
                let accepted = ld::<S>(&joint.accepted, chunk);
                st_where(simd, &mut joint.angle, chunk, worse, accepted);
            }
            let stuck = simd.and_m64s(
                worse,
                simd.greater_than_f64s(raised, simd.mul_f64s(k(MAX_BOOST), reach2)),
            );
            if any(simd, stuck) {
                over(simd, block, n, chunk, stuck, give_up, STALLED);
                going = simd.and_m64s(going, simd.not_m64s(stuck));
            }
            // The kinematics again at the accepted pose, for the lanes that went back.
            let mut again = [(zero, zero); MAX_LANE_JOINTS];
            let (x, y, _) = kinematics(simd, block, n, chunk, &mut again);
            tip_x = select(simd, worse, x, tip_x);
            tip_y = select(simd, worse, y, tip_y);
            for (column, fresh) in columns.iter_mut().zip(&again).take(n) {
                column.0 = select(simd, worse, fresh.0, column.0);
                column.1 = select(simd, worse, fresh.1, column.1);
            }
        }
        if any(simd, kept) {
            for joint in block.joints.iter_mut().take(n) {
                let angle = ld::<S>(&joint.angle, chunk);
                st_where(simd, &mut joint.accepted, chunk, kept, angle);
            }
        }
        // The stall rule, over windows of `stall_window` iterations.
        let runs = &mut block.runs;
        if settings.stall_window > 0 {
            let window = simd.add_f64s(ld::<S>(&runs.window, chunk), k(1.0));
            let full = simd.and_m64s(
                going,
                simd.greater_than_or_equal_f64s(window, k(f64::from(settings.stall_window))),
            );
            st_where(simd, &mut runs.window, chunk, going, window);
            if any(simd, full) {
                let attempt_best = ld::<S>(&runs.attempt_best, chunk);
                let window_best = ld::<S>(&runs.window_best, chunk);
                let stalled = simd.and_m64s(
                    full,
                    simd.greater_than_f64s(
                        attempt_best,
                        simd.mul_f64s(window_best, k(1.0 - STALL_IMPROVEMENT)),
                    ),
                );
                let next = simd.and_m64s(full, simd.not_m64s(stalled));
                st_where(simd, &mut runs.window_best, chunk, next, attempt_best);
                st_where(simd, &mut runs.window, chunk, next, zero);
                if any(simd, stalled) {
                    over(simd, block, n, chunk, stalled, give_up, STALLED);
                    going = simd.and_m64s(going, simd.not_m64s(stalled));
                }
            }
        }
        if !any(simd, going) {
            continue;
        }
        // The step. A first step towards a target out of reach takes the straight chain
        // pointing at it where the limits allow (lane by lane: it is rare).
        let runs = &block.runs;
        let first = simd.and_m64s(
            going,
            simd.and_m64s(
                simd.equal_f64s(ld::<S>(&runs.iterations, chunk), zero),
                simd.greater_than_f64s(oor, threshold),
            ),
        );
        let mut straight = simd.equal_f64s(zero, k(1.0));
        let mut straight_motion = zero;
        if any(simd, first) {
            (straight, straight_motion) = straight_lanes(simd, block, n, chunk, first);
        }
        let held_going = simd.and_m64s(going, simd.not_m64s(straight));
        let mut motion = straight_motion;
        if any(simd, held_going) {
            let stepped = held_step(
                simd,
                block,
                n,
                chunk,
                settings,
                held_going,
                (tip_x, tip_y),
                (&columns, &mut deltas),
            );
            motion = select(simd, held_going, stepped, motion);
        }
        let runs = &mut block.runs;
        let iterations = simd.add_f64s(ld::<S>(&runs.iterations, chunk), k(1.0));
        st_where(simd, &mut runs.iterations, chunk, going, iterations);
        let still = simd.and_m64s(going, simd.less_than_f64s(motion, k(STILL_MOTION)));
        if any(simd, still) {
            over(simd, block, n, chunk, still, give_up, STALLED);
        }
    }
}

/// The lanes of `mask` end at their best pose with `code`.
#[inline(always)]
fn end_lanes<S: Simd>(
    simd: S,
    block: &mut Block,
    n: usize,
    chunk: usize,
    mask: S::m64s,
    code: f64,
) {
    for joint in block.joints.iter_mut().take(n) {
        let best = ld::<S>(&joint.best, chunk);
        st_where(simd, &mut joint.angle, chunk, mask, best);
    }
    let best = ld::<S>(&block.runs.best, chunk);
    st_where(simd, &mut block.runs.distance, chunk, mask, best);
    st_where(
        simd,
        &mut block.runs.status,
        chunk,
        mask,
        simd.splat_f64s(code),
    );
}

/// The attempt of the lanes of `mask` is over: they go to the search (`give_up` is
/// [`SEARCH`] where the settings allow restarts) or end with `code`.
#[inline(always)]
fn over<S: Simd>(
    simd: S,
    block: &mut Block,
    n: usize,
    chunk: usize,
    mask: S::m64s,
    give_up: f64,
    code: f64,
) {
    if give_up == SEARCH {
        st_where(
            simd,
            &mut block.runs.status,
            chunk,
            mask,
            simd.splat_f64s(SEARCH),
        );
    } else {
        end_lanes(simd, block, n, chunk, mask, code);
    }
}

/// The straight chain pointing at the target, for the lanes of `mask` whose limits allow
/// it: returns those lanes and each one's largest change.
#[inline(always)]
fn straight_lanes<S: Simd>(
    simd: S,
    block: &mut Block,
    n: usize,
    chunk: usize,
    mask: S::m64s,
) -> (S::m64s, S::f64s) {
    let w = S::F64_LANES;
    let mut taken = [0.0f64; BLOCK];
    let mut motions = [0.0f64; BLOCK];
    let mut lanes = [0.0f64; BLOCK];
    st::<S>(
        &mut lanes,
        chunk,
        select(simd, mask, simd.splat_f64s(1.0), simd.splat_f64s(0.0)),
    );
    for k in chunk * w..chunk * w + w {
        if lanes[k] == 0.0 {
            continue;
        }
        let runs = &block.runs;
        let towards = Point::new(
            runs.target_x[k] - runs.base_x[k],
            runs.target_y[k] - runs.base_y[k],
        );
        let first = nearest_turn(heading(towards), block.joints[0].angle[k]);
        let pose = |j: usize| if j == 0 { first } else { 0.0 };
        let allowed = (0..n).all(|j| {
            let joint = &block.joints[j];
            joint.min[k] <= pose(j) && pose(j) <= joint.max[k]
        });
        if !allowed {
            continue;
        }
        let mut motion: f64 = 0.0;
        for j in 0..n {
            let joint = &mut block.joints[j];
            motion = motion.max((pose(j) - joint.angle[k]).abs());
            joint.angle[k] = pose(j);
        }
        taken[k] = 1.0;
        motions[k] = motion;
    }
    let taken = simd.equal_f64s(ld::<S>(&taken, chunk), simd.splat_f64s(1.0));
    (taken, ld::<S>(&motions, chunk))
}

/// `LimitAware`'s active-set step for the lanes of `mask` (see
/// `methods::limit_aware::held_step`): returns each lane's largest change.
#[inline(always)]
#[allow(
    clippy::too_many_arguments,
    reason = "the kernel's state, passed apart for borrows"
)]
fn held_step<S: Simd>(
    simd: S,
    block: &mut Block,
    n: usize,
    chunk: usize,
    settings: &SolverSettings,
    mask: S::m64s,
    (tip_x, tip_y): (S::f64s, S::f64s),
    (columns, deltas): (&Columns<S>, &mut Values<S>),
) -> S::f64s {
    let k = |v: f64| simd.splat_f64s(v);
    let zero = k(0.0);
    let one = k(1.0);
    let runs = &block.runs;
    let reach = ld::<S>(&runs.reach, chunk);
    let boost = ld::<S>(&runs.boost, chunk);
    // The task step, bounded to MAX_TASK_STEP of the reach.
    let fraction = k(settings.step_fraction);
    let mut ex = simd.mul_f64s(
        simd.sub_f64s(ld::<S>(&runs.target_x, chunk), tip_x),
        fraction,
    );
    let mut ey = simd.mul_f64s(
        simd.sub_f64s(ld::<S>(&runs.target_y, chunk), tip_y),
        fraction,
    );
    let cap = simd.mul_f64s(k(MAX_TASK_STEP), reach);
    let e2 = simd.add_f64s(simd.mul_f64s(ex, ex), simd.mul_f64s(ey, ey));
    let long = simd.greater_than_f64s(e2, simd.mul_f64s(k(0.99), simd.mul_f64s(cap, cap)));
    if any(simd, long) {
        let len = simd.sqrt_f64s(e2);
        let over = simd.and_m64s(long, simd.greater_than_f64s(len, cap));
        let shrink = simd.div_f64s(cap, len);
        ex = select(simd, over, simd.mul_f64s(ex, shrink), ex);
        ey = select(simd, over, simd.mul_f64s(ey, shrink), ey);
    }
    let reach2 = simd.mul_f64s(reach, reach);
    let region2 = simd.mul_f64s(k(SINGULAR_REGION * SINGULAR_REGION), reach2);
    let damping2 = simd.mul_f64s(k(settings.damping * settings.damping), reach2);
    let mut held = [simd.equal_f64s(zero, one); MAX_LANE_JOINTS];
    for (h, joint) in held.iter_mut().zip(&block.joints).take(n) {
        *h = simd.equal_f64s(ld::<S>(&joint.held, chunk), one);
    }
    let mut scale = one;
    // Lanes whose held set still changes (the others' passes give what they gave).
    let mut open = mask;
    for _ in 0..=2 * n {
        // J Jᵀ over the free joints.
        let (mut a, mut b, mut c) = (zero, zero, zero);
        for j in 0..n {
            let (x, y) = columns[j];
            let free = simd.not_m64s(held[j]);
            a = simd.add_f64s(a, select(simd, free, simd.mul_f64s(x, x), zero));
            b = simd.add_f64s(b, select(simd, free, simd.mul_f64s(x, y), zero));
            c = simd.add_f64s(c, select(simd, free, simd.mul_f64s(y, y), zero));
        }
        // The adaptive damping: 0 away from singular poses.
        let mean = simd.mul_f64s(k(0.5), simd.add_f64s(a, c));
        let h = simd.mul_f64s(k(0.5), simd.sub_f64s(a, c));
        let gap2 = simd.add_f64s(simd.mul_f64s(h, h), simd.mul_f64s(b, b));
        let over = simd.sub_f64s(mean, region2);
        let near = simd.or_m64s(
            simd.less_than_f64s(over, zero),
            simd.less_than_f64s(simd.mul_f64s(over, over), gap2),
        );
        let smallest = simd.sub_f64s(mean, simd.sqrt_f64s(gap2));
        let smallest = select(simd, simd.less_than_f64s(smallest, zero), zero, smallest);
        let share = simd.sub_f64s(one, simd.div_f64s(smallest, region2));
        let share = select(simd, simd.less_than_f64s(share, zero), zero, share);
        let share = select(simd, near, share, zero);
        let lambda2 = simd.add_f64s(simd.mul_f64s(damping2, share), boost);
        // y = (J Jᵀ + λ² I)⁻¹ e, a millionth of the trace more where that is singular.
        let trace = simd.add_f64s(a, c);
        let det = |l: S::f64s| {
            simd.sub_f64s(
                simd.mul_f64s(simd.add_f64s(a, l), simd.add_f64s(c, l)),
                simd.mul_f64s(b, b),
            )
        };
        let d = det(lambda2);
        let singular = simd.or_m64s(
            simd.not_m64s(simd.equal_f64s(d, d)),
            simd.less_than_or_equal_f64s(d, simd.mul_f64s(simd.mul_f64s(k(1e-12), trace), trace)),
        );
        let lifted = simd.add_f64s(
            lambda2,
            simd.add_f64s(simd.mul_f64s(k(1e-6), trace), k(1e-150)),
        );
        let lambda2 = select(simd, singular, lifted, lambda2);
        let d = select(simd, singular, det(lambda2), d);
        let (a2, c2) = (simd.add_f64s(a, lambda2), simd.add_f64s(c, lambda2));
        let inv = simd.div_f64s(one, d);
        let yx = simd.mul_f64s(
            simd.sub_f64s(simd.mul_f64s(c2, ex), simd.mul_f64s(b, ey)),
            inv,
        );
        let yy = simd.mul_f64s(
            simd.sub_f64s(simd.mul_f64s(a2, ey), simd.mul_f64s(b, ex)),
            inv,
        );
        // Each joint's change, and the factor that bounds the largest free one.
        let mut largest = zero;
        for j in 0..n {
            let (x, y) = columns[j];
            let delta = simd.add_f64s(simd.mul_f64s(x, yx), simd.mul_f64s(y, yy));
            deltas[j] = select(simd, open, delta, deltas[j]);
            let size = abs(simd, deltas[j]);
            let bigger = simd.and_m64s(
                simd.not_m64s(held[j]),
                simd.greater_than_f64s(size, largest),
            );
            largest = select(simd, bigger, size, largest);
        }
        let step = k(MAX_JOINT_STEP);
        let bounded = select(
            simd,
            simd.greater_than_f64s(largest, step),
            simd.div_f64s(step, largest),
            one,
        );
        scale = select(simd, open, bounded, scale);
        // Hold the free joints the step would push past a limit; else free the held ones
        // it would move back inside.
        let mut changed = simd.equal_f64s(zero, one);
        let mut inside = [changed; MAX_LANE_JOINTS];
        for j in 0..n {
            let joint = &block.joints[j];
            let next = simd.add_f64s(
                ld::<S>(&joint.angle, chunk),
                simd.mul_f64s(deltas[j], scale),
            );
            inside[j] = simd.and_m64s(
                simd.less_than_or_equal_f64s(ld::<S>(&joint.min, chunk), next),
                simd.less_than_or_equal_f64s(next, ld::<S>(&joint.max, chunk)),
            );
            let hold = simd.and_m64s(
                open,
                simd.and_m64s(simd.not_m64s(held[j]), simd.not_m64s(inside[j])),
            );
            held[j] = simd.or_m64s(held[j], hold);
            changed = simd.or_m64s(changed, hold);
        }
        let release = simd.and_m64s(open, simd.not_m64s(changed));
        let mut freed = simd.equal_f64s(zero, one);
        for j in 0..n {
            let free = simd.and_m64s(release, simd.and_m64s(held[j], inside[j]));
            held[j] = simd.and_m64s(held[j], simd.not_m64s(free));
            freed = simd.or_m64s(freed, free);
        }
        open = simd.and_m64s(open, simd.or_m64s(changed, freed));
        if !any(simd, open) {
            break;
        }
    }
    // Each joint to its step, a held one to the limit it pushed against.
    let mut motion = zero;
    for j in 0..n {
        let joint = &mut block.joints[j];
        let angle = ld::<S>(&joint.angle, chunk);
        let (min, max) = (ld::<S>(&joint.min, chunk), ld::<S>(&joint.max, chunk));
        let next = simd.add_f64s(angle, simd.mul_f64s(deltas[j], scale));
        let clamped = select(simd, simd.less_than_f64s(next, min), min, next);
        let clamped = select(simd, simd.greater_than_f64s(clamped, max), max, clamped);
        // A NaN step (never, with the lift above) would go to the value nearest 0 in range.
        let nan = simd.not_m64s(simd.equal_f64s(next, next));
        let nearest = select(simd, simd.less_than_f64s(zero, min), min, zero);
        let nearest = select(simd, simd.greater_than_f64s(nearest, max), max, nearest);
        let next = select(simd, nan, nearest, clamped);
        let change = abs(simd, simd.sub_f64s(next, angle));
        motion = select(simd, simd.greater_than_f64s(change, motion), change, motion);
        st_where(simd, &mut joint.angle, chunk, mask, next);
        let h = select(simd, held[j], one, zero);
        st_where(simd, &mut joint.held, chunk, mask, h);
    }
    motion
}

#[cfg(test)]
mod tests;
