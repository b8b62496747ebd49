//! The lanes' iteration: a group of lanes (two vectors side by side) runs
//! [`Run`](crate::solver::Run)'s iteration for `LimitAware`, lane by lane, over the lane
//! types of [`vector`](super::vector), in named steps.

use pulp::{Simd, WithSimd};

use super::vector::{F, Group, M, PAIR, merge, opaque, sin_cos_all};
use super::{
    BLOCK, Block, CAPPED, MAX_LANE_JOINTS, MOVING, OUT_OF_REACH, REACHED, RESTART_CAPPED,
    RESTART_STALLED, RESTART_STILL, SEARCH, STALLED, STARTING,
};
use crate::solver::angle::{heading, nearest_turn};
use crate::solver::chain::{KERNEL_RANGE, Point};
use crate::solver::run::OPTIMAL_SHARE;
use crate::solver::settings::{
    MAX_BOOST, MAX_JOINT_STEP, MAX_TASK_STEP, MIN_BOOST, SINGULAR_REGION, STALL_IMPROVEMENT,
    STILL_MOTION, SolverSettings,
};

/// One block's iterations, for the instruction set `pulp` chose.
pub(super) struct Kernel<'a> {
    pub(super) block: &'a mut Block,
    pub(super) n: usize,
    pub(super) settings: &'a SolverSettings,
    pub(super) budget: u32,
}

impl WithSimd for Kernel<'_> {
    /// The lane-iterations run (a group's lanes, each iteration it ran).
    type Output = u64;

    #[inline(always)]
    fn with_simd<S: Simd>(self, simd: S) -> Self::Output {
        let group = S::F64_LANES * PAIR;
        debug_assert!(BLOCK.is_multiple_of(group));
        let Self {
            block,
            n,
            settings,
            budget,
        } = self;
        // The usual joint counts as constants, so that every loop over the joints unrolls.
        match n {
            3 => iterate_block(simd, block, 3, settings, budget),
            4 => iterate_block(simd, block, 4, settings, budget),
            5 => iterate_block(simd, block, 5, settings, budget),
            6 => iterate_block(simd, block, 6, settings, budget),
            n => iterate_block(simd, block, n, settings, budget),
        }
    }
}

/// Up to `budget` iterations of each group of lanes of `block`: returns the
/// lane-iterations run (a group's lanes, each iteration it ran).
#[inline(always)]
fn iterate_block<S: Simd>(
    simd: S,
    block: &mut Block,
    n: usize,
    settings: &SolverSettings,
    budget: u32,
) -> u64 {
    let group = S::F64_LANES * PAIR;
    let mut ran = 0;
    for g in 0..BLOCK / group {
        let lanes = Group { simd, g };
        let iterations = iterate_group(lanes, block, n, settings, budget);
        ran += u64::from(iterations) * group as u64;
    }
    ran
}

/// The tips of a group's lanes, x and y.
type Tip<S> = (F<S>, F<S>);

/// Each joint's Jacobian column (or pivot) in a group's lanes, x and y.
type Columns<S> = [(F<S>, F<S>); MAX_LANE_JOINTS];

/// The kinematics at the lanes' angles: each joint's pivot and Jacobian column, and the
/// tip. Where a heading is beyond the kernels' range (or NaN), `far` is set for its lane.
#[inline(always)]
fn kinematics<S: Simd>(
    lanes: Group<S>,
    block: &Block,
    n: usize,
    columns: &mut Columns<S>,
) -> (F<S>, F<S>, M<S>) {
    let mut heading = lanes.k(0.0);
    let mut px = lanes.ld(&block.runs.base_x);
    let mut py = lanes.ld(&block.runs.base_y);
    let range = lanes.k(KERNEL_RANGE);
    let mut inside = !M::none(lanes.simd);
    for (joint, column) in block.joints.iter().zip(columns.iter_mut()).take(n) {
        heading = heading + lanes.ld(&joint.angle);
        inside = inside & heading.abs().lt(range);
        let (sin, cos) = sin_cos_all(heading);
        *column = (px, py);
        let length = lanes.ld(&joint.length);
        px = px + -sin * length;
        py = py + cos * length;
    }
    // Each column (0, 0, 1) × (tip − pivot).
    for column in columns.iter_mut().take(n) {
        let (x, y) = *column;
        *column = (-(py - y), px - x);
    }
    (px, py, !inside)
}

/// Up to `budget` iterations of the lanes of the group: [`Run`](crate::solver::Run)'s iteration
/// for `LimitAware` (limits on, full steps, no goals beside the position), lane by lane.
#[inline(always)]
fn iterate_group<S: Simd>(
    lanes: Group<S>,
    block: &mut Block,
    n: usize,
    settings: &SolverSettings,
    budget: u32,
) -> u32 {
    let zero = lanes.k(0.0);
    let mut columns = [(zero, zero); MAX_LANE_JOINTS];
    let mut deltas = [zero; MAX_LANE_JOINTS];
    let give_up = if settings.restarts > 0 {
        SEARCH
    } else {
        f64::NAN
    };
    for ran in 0..budget {
        let status = lanes.ld(&block.runs.status);
        let starting = status.eq(lanes.k(STARTING));
        let mut active = status.eq(lanes.k(MOVING)) | starting;
        if !active.any() {
            return ran;
        }
        let begun = starting.any();
        if begun {
            begin(lanes, block, n, starting);
        }
        let (tip_x, tip_y, far) = kinematics(lanes, block, n, &mut columns);
        // A lane beyond the polynomial kernels' range is the single-chain solver's to run.
        if (active & far).any() {
            lanes.st_where(&mut block.runs.status, active & far, lanes.k(SEARCH));
            active = active.but(far);
        }
        let starting = begun.then_some(starting);
        let score = score_lanes(lanes, block, n, active, starting, (tip_x, tip_y));
        let going = end_finished(lanes, block, n, settings, (active, score), give_up);
        let (going, tip) = damp(lanes, block, n, (going, score), give_up, &mut columns);
        let going = going.but(stall_rule(lanes, block, n, settings, going, give_up));
        if going.any() {
            let tip = tip.unwrap_or((tip_x, tip_y));
            step(
                lanes,
                block,
                n,
                settings,
                (going, tip),
                (&columns, &mut deltas),
                give_up,
            );
        }
    }
    budget
}

/// The error at each `active` lane's pose, stored as its distance (for the lanes `starting`,
/// as the best of its run, its attempt and its window too: the start's error, as
/// `Run::start` takes it, is the first iteration's); a lane's pose kept as its best where
/// it beat it. Returns the error.
#[inline(always)]
fn score_lanes<S: Simd>(
    lanes: Group<S>,
    block: &mut Block,
    n: usize,
    active: M<S>,
    starting: Option<M<S>>,
    (tip_x, tip_y): (F<S>, F<S>),
) -> F<S> {
    let runs = &mut block.runs;
    let (target_x, target_y) = (lanes.ld(&runs.target_x), lanes.ld(&runs.target_y));
    let (dx, dy) = (tip_x - target_x, tip_y - target_y);
    let score = (dx * dx + dy * dy).sqrt();
    lanes.st_where(&mut runs.distance, active, score);
    if let Some(starting) = starting {
        for field in [
            &mut runs.best,
            &mut runs.attempt_best,
            &mut runs.window_best,
        ] {
            lanes.st_where(field, starting, score);
        }
    }
    // The best pose so far.
    let better = active & score.lt(lanes.ld(&runs.best));
    if better.any() {
        let better = opaque(better);
        lanes.st_bits(&mut runs.best, better, score);
        for joint in block.joints.iter_mut().take(n) {
            let angle = lanes.ld(&joint.angle);
            lanes.st_bits(&mut joint.best, better, angle);
        }
    }
    let runs = &mut block.runs;
    let attempt_best = lanes.ld(&runs.attempt_best);
    let attempt_best = score.lt(attempt_best).pick(score, attempt_best);
    lanes.st_where(&mut runs.attempt_best, active, attempt_best);
    score
}

/// The `active` lanes whose run this iteration's error (`score`) ends: met (reached), out
/// of reach and as near as any pose gets, or at the iteration cap ([`over`]). Returns the
/// lanes still going.
#[inline(always)]
fn end_finished<S: Simd>(
    lanes: Group<S>,
    block: &mut Block,
    n: usize,
    settings: &SolverSettings,
    (active, score): (M<S>, F<S>),
    give_up: f64,
) -> M<S> {
    let runs = &mut block.runs;
    let threshold = lanes.ld(&runs.threshold);
    // Met: reached.
    let met = active & score.le(threshold);
    lanes.st_where(&mut runs.status, met, lanes.k(REACHED));
    let mut going = active.but(met);
    // Out of reach and as near as any pose gets: done, at the best pose.
    if settings.stall_window > 0 {
        let reach = lanes.ld(&runs.reach);
        let oor = lanes.ld(&runs.out_of_reach);
        let optimal = oor.gt(threshold) & (score - oor).le((reach + oor) * OPTIMAL_SHARE);
        let end = going & optimal;
        if end.any() {
            end_lanes(lanes, block, n, end, OUT_OF_REACH);
            going = going.but(end);
        }
    }
    let iterations = lanes.ld(&block.runs.iterations);
    let capped = going & iterations.ge(lanes.k(f64::from(settings.max_iterations)));
    if capped.any() {
        over(lanes, block, n, capped, give_up, (CAPPED, RESTART_CAPPED));
        going = going.but(capped);
    }
    going
}

/// Levenberg–Marquardt for the lanes `going`: a step that made things worse (`score` above
/// the accepted pose's) is undone, and the next from the accepted pose more damped (a lane
/// damped past the most has stalled, [`over`]); else the pose is accepted and the damping
/// eased. Returns the lanes still going, and where lanes went back, the tips of the poses
/// the step goes from (their kinematics again, in `columns`).
#[inline(always)]
fn damp<S: Simd>(
    lanes: Group<S>,
    block: &mut Block,
    n: usize,
    (mut going, score): (M<S>, F<S>),
    give_up: f64,
    columns: &mut Columns<S>,
) -> (M<S>, Option<Tip<S>>) {
    let runs = &mut block.runs;
    let reach = lanes.ld(&runs.reach);
    let reach2 = reach * reach;
    let min_boost = reach2 * MIN_BOOST;
    let boost = lanes.ld(&runs.boost);
    let worse = going & score.gt(lanes.ld(&runs.accepted));
    let kept = going.but(worse);
    // (boost · 10).max(MIN_BOOST · reach²), as `f64::max` for these finite values.
    let tenfold = boost * 10.0;
    let raised = tenfold.lt(min_boost).pick(min_boost, tenfold);
    let eased = boost.gt(min_boost).pick(boost / 3.0, lanes.k(0.0));
    let kept_bits = opaque(kept);
    lanes.st_where(&mut runs.boost, worse, raised);
    lanes.st_bits(&mut runs.boost, kept_bits, eased);
    lanes.st_bits(&mut runs.accepted, kept_bits, score);
    let mut tip = None;
    if worse.any() {
        let worse_bits = opaque(worse);
        let accepted_distance = lanes.ld(&runs.accepted);
        lanes.st_bits(&mut runs.distance, worse_bits, accepted_distance);
        for joint in block.joints.iter_mut().take(n) {
            let accepted = lanes.ld(&joint.accepted);
            lanes.st_bits(&mut joint.angle, worse_bits, accepted);
        }
        let stuck = worse & raised.gt(reach2 * MAX_BOOST);
        if stuck.any() {
            over(lanes, block, n, stuck, give_up, (STALLED, RESTART_STALLED));
            going = going.but(stuck);
        }
        // The kinematics again at the accepted pose, for the lanes that went back. The
        // other lanes' angles are those of this iteration's kinematics (the lanes that
        // ended no longer step), so their columns and tips come out the same.
        let (tip_x, tip_y, _) = kinematics(lanes, block, n, columns);
        tip = Some((tip_x, tip_y));
    }
    if kept.any() {
        for joint in block.joints.iter_mut().take(n) {
            let angle = lanes.ld(&joint.angle);
            lanes.st_bits(&mut joint.accepted, kept_bits, angle);
        }
    }
    (going, tip)
}

/// The stall rule for the lanes `going`, over windows of `stall_window` iterations: a lane
/// whose attempt gained too little over a full window has stalled ([`over`]). Returns the
/// lanes that stalled.
#[inline(always)]
fn stall_rule<S: Simd>(
    lanes: Group<S>,
    block: &mut Block,
    n: usize,
    settings: &SolverSettings,
    going: M<S>,
    give_up: f64,
) -> M<S> {
    let runs = &mut block.runs;
    let mut stalled = M::none(lanes.simd);
    if settings.stall_window > 0 {
        let window = lanes.ld(&runs.window) + 1.0;
        let full = going & window.ge(lanes.k(f64::from(settings.stall_window)));
        lanes.st_where(&mut runs.window, going, window);
        if full.any() {
            let attempt_best = lanes.ld(&runs.attempt_best);
            let window_best = lanes.ld(&runs.window_best);
            stalled = full & attempt_best.gt(window_best * (1.0 - STALL_IMPROVEMENT));
            let next = full.but(stalled);
            lanes.st_where(&mut runs.window_best, next, attempt_best);
            lanes.st_where(&mut runs.window, next, lanes.k(0.0));
            if stalled.any() {
                over(
                    lanes,
                    block,
                    n,
                    stalled,
                    give_up,
                    (STALLED, RESTART_STALLED),
                );
            }
        }
    }
    stalled
}

/// The step of the lanes `going` from their tips: a first step towards a target out of
/// reach takes the straight chain pointing at it where the limits allow (lane by lane: it
/// is rare), every other the active-set step ([`held_step`]). The iteration is counted, and
/// a lane that barely moved has stalled ([`over`]).
#[inline(always)]
fn step<S: Simd>(
    lanes: Group<S>,
    block: &mut Block,
    n: usize,
    settings: &SolverSettings,
    (going, tip): (M<S>, (F<S>, F<S>)),
    (columns, deltas): (&Columns<S>, &mut [F<S>; MAX_LANE_JOINTS]),
    give_up: f64,
) {
    let zero = lanes.k(0.0);
    let runs = &block.runs;
    let oor = lanes.ld(&runs.out_of_reach);
    let threshold = lanes.ld(&runs.threshold);
    let first = going & lanes.ld(&runs.iterations).eq(zero) & oor.gt(threshold);
    let mut straight = M::none(lanes.simd);
    let mut motion = zero;
    if first.any() {
        (straight, motion) = straight_lanes(lanes, block, n, first);
    }
    let held_going = going.but(straight);
    if held_going.any() {
        let stepped = held_step(
            lanes,
            block,
            n,
            settings,
            held_going,
            tip,
            (columns, deltas),
        );
        motion = held_going.pick(stepped, motion);
    }
    let runs = &mut block.runs;
    let iterations = lanes.ld(&runs.iterations) + 1.0;
    lanes.st_where(&mut runs.iterations, going, iterations);
    let still = going & motion.lt(lanes.k(STILL_MOTION));
    if still.any() {
        over(lanes, block, n, still, give_up, (STALLED, RESTART_STILL));
    }
}

/// The runs of the lanes of `mask` set up from their angles and targets, as
/// [`Run::start`](crate::solver::Solve::start) sets one up (the error at the start pose is the
/// first iteration's, taken there).
#[inline(always)]
fn begin<S: Simd>(lanes: Group<S>, block: &mut Block, n: usize, mask: M<S>) {
    let k = |v: f64| lanes.k(v);
    let bits = opaque(mask);
    for joint in block.joints.iter_mut().take(n) {
        let angle = lanes.ld(&joint.angle);
        lanes.st_bits(&mut joint.start, bits, angle);
        lanes.st_bits(&mut joint.best, bits, angle);
        lanes.st_bits(&mut joint.held, bits, k(0.0));
    }
    let runs = &mut block.runs;
    // `out_of_reach`: (d − reach).max(inner − d).max(0), d the base's distance to the target.
    let dx = lanes.ld(&runs.base_x) - lanes.ld(&runs.target_x);
    let dy = lanes.ld(&runs.base_y) - lanes.ld(&runs.target_y);
    let d = (dx * dx + dy * dy).sqrt();
    let beyond = d - lanes.ld(&runs.reach);
    let within = lanes.ld(&runs.inner) - d;
    let bound = beyond.lt(within).pick(within, beyond);
    let bound = bound.lt(k(0.0)).pick(k(0.0), bound);
    lanes.st_bits(&mut runs.out_of_reach, bits, bound);
    for (field, value) in [
        (&mut runs.iterations, 0.0),
        (&mut runs.boost, 0.0),
        (&mut runs.accepted, f64::INFINITY),
        (&mut runs.window, 0.0),
        (&mut runs.status, MOVING),
    ] {
        lanes.st_bits(field, bits, k(value));
    }
}

/// The lanes of `mask` end at their best pose with `code`.
#[inline(always)]
fn end_lanes<S: Simd>(lanes: Group<S>, block: &mut Block, n: usize, mask: M<S>, code: f64) {
    let bits = opaque(mask);
    for joint in block.joints.iter_mut().take(n) {
        let best = lanes.ld(&joint.best);
        lanes.st_bits(&mut joint.angle, bits, best);
    }
    let best = lanes.ld(&block.runs.best);
    lanes.st_bits(&mut block.runs.distance, bits, best);
    lanes.st_bits(&mut block.runs.status, bits, lanes.k(code));
}

/// The attempt of the lanes of `mask` is over: they go to the search with `restart` (where
/// `give_up` is [`SEARCH`]: the settings allow restarts) or end with `code`.
#[inline(always)]
fn over<S: Simd>(
    lanes: Group<S>,
    block: &mut Block,
    n: usize,
    mask: M<S>,
    give_up: f64,
    (code, restart): (f64, f64),
) {
    if give_up == SEARCH {
        lanes.st_where(&mut block.runs.status, mask, lanes.k(restart));
    } else {
        end_lanes(lanes, block, n, mask, code);
    }
}

/// The straight chain pointing at the target, for the lanes of `mask` whose limits allow
/// it: returns those lanes and each one's largest change.
#[inline(always)]
fn straight_lanes<S: Simd>(
    lanes: Group<S>,
    block: &mut Block,
    n: usize,
    mask: M<S>,
) -> (M<S>, F<S>) {
    let mut taken = [0.0f64; BLOCK];
    let mut motions = [0.0f64; BLOCK];
    let mut chosen = [0.0f64; BLOCK];
    lanes.st(&mut chosen, mask.pick(lanes.k(1.0), lanes.k(0.0)));
    for k in lanes.range() {
        if chosen[k] == 0.0 {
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
    (lanes.ld(&taken).eq(lanes.k(1.0)), lanes.ld(&motions))
}

/// `LimitAware`'s active-set step for the lanes of `mask` (see
/// `methods::limit_aware::held_step`): returns each lane's largest change.
#[inline(always)]
#[allow(
    clippy::too_many_arguments,
    reason = "the kernel's state, passed apart for borrows"
)]
fn held_step<S: Simd>(
    lanes: Group<S>,
    block: &mut Block,
    n: usize,
    settings: &SolverSettings,
    mask: M<S>,
    tip: (F<S>, F<S>),
    (columns, deltas): (&Columns<S>, &mut [F<S>; MAX_LANE_JOINTS]),
) -> F<S> {
    let one = lanes.k(1.0);
    let runs = &block.runs;
    let reach = lanes.ld(&runs.reach);
    let boost = lanes.ld(&runs.boost);
    let error = task_step(lanes, block, settings, tip);
    let reach2 = reach * reach;
    let damping = Damping {
        region2: reach2 * (SINGULAR_REGION * SINGULAR_REGION),
        damping2: reach2 * (settings.damping * settings.damping),
        boost,
    };
    let mut held = [M::none(lanes.simd); MAX_LANE_JOINTS];
    for (h, joint) in held.iter_mut().zip(&block.joints).take(n) {
        *h = lanes.ld(&joint.held).eq(one);
    }
    let mut scale = one;
    // Lanes whose held set still changes (the others' passes give what they gave).
    let mut open = mask;
    for _ in 0..=2 * n {
        let (yx, yy) = damped_solve(lanes, n, columns, &held, error, &damping);
        // Each joint's change, and the factor that bounds the largest free one.
        let mut largest = lanes.k(0.0);
        let open_bits = opaque(open);
        for j in 0..n {
            let (x, y) = columns[j];
            deltas[j] = merge(open_bits, x * yx + y * yy, deltas[j]);
            let size = deltas[j].abs();
            let bigger = size.gt(largest).but(held[j]);
            largest = bigger.pick(size, largest);
        }
        let step = lanes.k(MAX_JOINT_STEP);
        let bounded = largest.gt(step).pick(step / largest, one);
        scale = open.pick(bounded, scale);
        open = open & rehold(lanes, block, n, open, &mut held, (deltas, scale));
        if !open.any() {
            break;
        }
    }
    take_step(lanes, block, n, mask, &held, (deltas, scale))
}

/// The task step of the tip towards the target, by the settings' step fraction, bounded to
/// [`MAX_TASK_STEP`] of the reach.
#[inline(always)]
fn task_step<S: Simd>(
    lanes: Group<S>,
    block: &Block,
    settings: &SolverSettings,
    (tip_x, tip_y): (F<S>, F<S>),
) -> (F<S>, F<S>) {
    let runs = &block.runs;
    let reach = lanes.ld(&runs.reach);
    let fraction = settings.step_fraction;
    let mut ex = (lanes.ld(&runs.target_x) - tip_x) * fraction;
    let mut ey = (lanes.ld(&runs.target_y) - tip_y) * fraction;
    let cap = reach * MAX_TASK_STEP;
    let e2 = ex * ex + ey * ey;
    let long = e2.gt(cap * cap * 0.99);
    if long.any() {
        let len = e2.sqrt();
        let over = long & len.gt(cap);
        let shrink = cap / len;
        ex = over.pick(ex * shrink, ex);
        ey = over.pick(ey * shrink, ey);
    }
    (ex, ey)
}

/// What sets a pass's damping: the singular region and the settings' damping, squared in
/// the frame's units, and the Levenberg–Marquardt boost.
struct Damping<S: Simd> {
    region2: F<S>,
    damping2: F<S>,
    boost: F<S>,
}

/// y = (J Jᵀ + λ² I)⁻¹ e over the free joints (not `held`), the damping adaptive (0 away
/// from singular poses), a millionth of the trace more where the system is singular.
#[inline(always)]
fn damped_solve<S: Simd>(
    lanes: Group<S>,
    n: usize,
    columns: &Columns<S>,
    held: &[M<S>; MAX_LANE_JOINTS],
    (ex, ey): (F<S>, F<S>),
    damping: &Damping<S>,
) -> (F<S>, F<S>) {
    let (zero, one) = (lanes.k(0.0), lanes.k(1.0));
    let Damping {
        region2,
        damping2,
        boost,
    } = *damping;
    // J Jᵀ over the free joints.
    let (mut a, mut b, mut c) = (zero, zero, zero);
    for j in 0..n {
        let (x, y) = columns[j];
        let free = !held[j];
        a = a + free.pick(x * x, zero);
        b = b + free.pick(x * y, zero);
        c = c + free.pick(y * y, zero);
    }
    // The adaptive damping: 0 away from singular poses.
    let mean = (a + c) * 0.5;
    let h = (a - c) * 0.5;
    let gap2 = h * h + b * b;
    let over = mean - region2;
    let near = over.lt(zero) | (over * over).lt(gap2);
    let smallest = mean - gap2.sqrt();
    let smallest = smallest.lt(zero).pick(zero, smallest);
    let share = one - smallest / region2;
    let share = share.lt(zero).pick(zero, share);
    let share = near.pick(share, zero);
    let lambda2 = damping2 * share + boost;
    let trace = a + c;
    let det = |l: F<S>| (a + l) * (c + l) - b * b;
    let d = det(lambda2);
    let singular = !d.eq(d) | d.le(trace * 1e-12 * trace);
    let lifted = lambda2 + (trace * 1e-6 + 1e-150);
    let lambda2 = singular.pick(lifted, lambda2);
    let d = singular.pick(det(lambda2), d);
    let (a2, c2) = (a + lambda2, c + lambda2);
    let inv = one / d;
    ((c2 * ex - b * ey) * inv, (a2 * ey - b * ex) * inv)
}

/// For the `open` lanes: holds the free joints the step would push past a limit; else frees
/// the held ones it would move back inside. Returns the lanes whose held set changed.
#[inline(always)]
fn rehold<S: Simd>(
    lanes: Group<S>,
    block: &Block,
    n: usize,
    open: M<S>,
    held: &mut [M<S>; MAX_LANE_JOINTS],
    (deltas, scale): (&[F<S>; MAX_LANE_JOINTS], F<S>),
) -> M<S> {
    let mut changed = M::none(lanes.simd);
    let mut inside = [changed; MAX_LANE_JOINTS];
    for j in 0..n {
        let joint = &block.joints[j];
        let next = lanes.ld(&joint.angle) + deltas[j] * scale;
        inside[j] = lanes.ld(&joint.min).le(next) & next.le(lanes.ld(&joint.max));
        let hold = open & !held[j] & !inside[j];
        held[j] = held[j] | hold;
        changed = changed | hold;
    }
    let release = open.but(changed);
    let mut freed = M::none(lanes.simd);
    for j in 0..n {
        let free = release & held[j] & inside[j];
        held[j] = held[j].but(free);
        freed = freed | free;
    }
    changed | freed
}

/// Each joint of the lanes of `mask` to its step, a held one to the limit it pushed
/// against, its held flag kept for the next step. Returns each lane's largest change.
#[inline(always)]
fn take_step<S: Simd>(
    lanes: Group<S>,
    block: &mut Block,
    n: usize,
    mask: M<S>,
    held: &[M<S>; MAX_LANE_JOINTS],
    (deltas, scale): (&[F<S>; MAX_LANE_JOINTS], F<S>),
) -> F<S> {
    let (zero, one) = (lanes.k(0.0), lanes.k(1.0));
    let mut motion = zero;
    let mask_bits = opaque(mask);
    for j in 0..n {
        let joint = &mut block.joints[j];
        let angle = lanes.ld(&joint.angle);
        let (min, max) = (lanes.ld(&joint.min), lanes.ld(&joint.max));
        let next = angle + deltas[j] * scale;
        let clamped = next.lt(min).pick(min, next);
        let clamped = clamped.gt(max).pick(max, clamped);
        // A NaN step (never, with the lift above) would go to the value nearest 0 in range.
        let nan = !next.eq(next);
        let nearest = zero.lt(min).pick(min, zero);
        let nearest = nearest.gt(max).pick(max, nearest);
        let next = nan.pick(nearest, clamped);
        let change = (next - angle).abs();
        motion = change.gt(motion).pick(change, motion);
        lanes.st_bits(&mut joint.angle, mask_bits, next);
        lanes.st_bits(&mut joint.held, mask_bits, held[j].pick(one, zero));
    }
    motion
}
