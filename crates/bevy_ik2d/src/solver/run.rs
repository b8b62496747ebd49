//! One run: one attempt (or several, with restarts) to reach one target, started at each
//! retarget and then advanced one iteration at a time, so that a caller can spread it over
//! frames (the plugin) or run it to the end (the command line, tests, benchmark). Each
//! iteration:
//!
//! 1. forward kinematics gives the end effector E and every pivot Pᵢ;
//! 2. the distance D = |T − E| is compared with the best seen (whose pose is remembered),
//!    with the threshold, the iteration cap and the stall checks;
//! 3. the Jacobian's columns are Jᵢ = (0, 0, 1) × (E − Pᵢ) (angles counter-clockwise);
//! 4. Δθ from the method's step rule (one file each in `methods/`);
//! 5. θ ← θ + Δθ, each angle then held in its limits when constraints are on.
//!
//! A run that ends short of the threshold leaves the chain in the best pose it saw. No
//! iteration allocates: the scratch buffers are sized when a run starts.

use super::PerJoint;
use super::angle::wrap_angle;
use super::chain::{Chain, MAX_COORDINATE, Point};
use super::goals::{Aim, Bend, Posture, on_side};
use super::interface::Solve;
use super::methods::{self, Scratch, Step};
use super::settings::{
    ANIMATED_STALL_SHARE, MAX_BOOST, MIN_BOOST, Method, STALL_IMPROVEMENT, STILL_MOTION,
    SolverSettings,
};
use super::status::{BadTarget, EndReason, RunStatus};
use attempt::mirror_across;

/// A first attempt of a run (no aim, bend or posture) made elsewhere, in lanes, as
/// [`Run::resume_attempt`] takes it: from `start` towards `target` (a target
/// [`start`](Solve::start) takes), it made `iterations` steps, came nearest at `best`
/// (`best_distance` away) and ended for `reason`, its nearest within the attempt
/// `attempt_best`.
#[derive(Clone, Copy, Debug)]
pub(super) struct Attempt<'a> {
    pub(super) start: &'a [f64],
    pub(super) target: Point,
    pub(super) iterations: u32,
    pub(super) best: &'a [f64],
    pub(super) best_distance: f64,
    pub(super) attempt_best: f64,
    pub(super) reason: EndReason,
}

/// The state of one attempt to reach one target.
#[derive(Clone, Debug)]
pub struct Run {
    target: Point,
    iterations: u32,
    /// The pose's error at the last evaluation, and the best pose's.
    error: Error,
    best: Error,
    best_angles: PerJoint<f64>,
    status: RunStatus,
    window_best: f64,
    window_iterations: u32,
    restarts: u32,
    reach: f64,
    attempt_rule: Method,
    attempt_iterations: u32,
    attempt_best: f64,
    start_angles: PerJoint<f64>,
    boost: f64,
    accepted_error: Error,
    accepted: PerJoint<f64>,
    pivots: PerJoint<Point>,
    columns: PerJoint<Point>,
    scratch: Scratch,
    out_of_reach: f64,
    attempt_start_best: f64,
    fruitless: u32,
    bend: Bend,
    aim: Option<Aim>,
    posture: Option<Posture>,
    /// The last iteration was the posture's (the goals met); the pull took them out again.
    pulled: bool,
    pull_lost: bool,
    /// This run's aim waits for the position to be met (after an aimed attempt fell short).
    aim_deferred: bool,
    /// Where a chain of three or more joints pulls its middle joint to bend the way asked.
    bend_point: Option<Point>,
    /// The first iteration mirrors the pose across the root–target line (its middle joint
    /// lay on the wrong side).
    mirror_first: bool,
    /// The sign the bend gave the middle joint at the last start (kept across runs, so
    /// that a pole near the root–target line holds its side).
    side: f64,
    /// A two-joint chain bent one way: the chain with its middle joint's range cut to the
    /// half of that sign, which every iteration of this run solves on (`narrow`), so that no
    /// attempt or restart bends the limb the other way.
    narrowed: Option<Box<Chain>>,
    narrow: bool,
    /// Set by `start`, taken by the first iteration: the tip at `start_angles`, whose
    /// Jacobian `pivots` and `columns` hold, so that the first iteration from the start
    /// pose does not evaluate it again.
    start_tip: Option<Point>,
    /// Set when the run ends reached, taken by the next start: the tip at `reached_angles`
    /// on links of `reached_lengths`, whose Jacobian `pivots` and `columns` still hold, so
    /// that a start from that very pose (a chain tracking a moving target starts each tick
    /// where the last run reached) does not evaluate it again.
    reached_tip: Option<Point>,
    reached_angles: PerJoint<f64>,
    reached_lengths: PerJoint<f64>,
}

impl Default for Run {
    fn default() -> Self {
        Self {
            target: Point::ZERO,
            iterations: 0,
            error: Error::ZERO,
            best: Error::ZERO,
            best_angles: PerJoint::new(),
            status: RunStatus::Reached,
            window_best: 0.0,
            window_iterations: 0,
            restarts: 0,
            reach: 0.0,
            attempt_rule: Method::LimitAware,
            attempt_iterations: 0,
            attempt_best: 0.0,
            start_angles: PerJoint::new(),
            boost: 0.0,
            accepted_error: Error::WORST,
            accepted: PerJoint::new(),
            pivots: PerJoint::new(),
            columns: PerJoint::new(),
            scratch: Scratch::default(),
            out_of_reach: 0.0,
            attempt_start_best: 0.0,
            fruitless: 0,
            bend: Bend::Free,
            aim: None,
            posture: None,
            pulled: false,
            pull_lost: false,
            aim_deferred: false,
            bend_point: None,
            mirror_first: false,
            side: 0.0,
            narrowed: None,
            narrow: false,
            start_tip: None,
            reached_tip: None,
            reached_angles: PerJoint::new(),
            reached_lengths: PerJoint::new(),
        }
    }
}

impl Solve for Run {
    fn start(
        &mut self,
        chain: &Chain,
        angles: &[f64],
        target: Point,
        settings: &SolverSettings,
    ) -> Result<RunStatus, BadTarget> {
        check_target(target)?;
        let n = chain.len();
        self.pivots.resize(n, Point::ZERO);
        self.columns.resize(n, Point::ZERO);
        self.scratch.start(n);
        self.best_angles.clear();
        self.best_angles.extend_from_slice(&angles[..n]);
        // Sized only: an attempt's first iteration always takes its pose as the accepted one
        // (`accepted_error` is the worst), so nothing reads these values before then.
        self.accepted.resize(n, 0.0);
        self.start_angles.clear();
        self.start_angles.extend_from_slice(&angles[..n]);
        self.accepted_error = Error::WORST;
        self.boost = 0.0;
        self.attempt_rule = settings.method;
        self.attempt_iterations = 0;
        self.target = target;
        self.iterations = 0;
        // A run started on one that had not ended (a target that moves every tick, each
        // run one tick's iterations) goes on with its restarts where that one stood, one
        // short of the cap: each such run's attempt from its start pose stalls where the
        // last one did, and the restarts before it would be made again, never reaching
        // the random poses that can find a way round.
        self.restarts = carried_restarts(self.status == RunStatus::Moving, self.restarts, settings);
        self.reach = chain.reach();
        // The Jacobian rather than the tip alone: the first iteration starts from it. The
        // last run's, if it reached this very pose on these links.
        let tip = match self.reached_tip.take() {
            Some(tip) if self.reached_here(chain, angles) => tip,
            _ => chain.jacobian(angles, &mut self.pivots, &mut self.columns),
        };
        // Sized here, so that the iteration that reaches does not allocate.
        self.reached_angles.resize(n, 0.0);
        self.reached_lengths.resize(n, 0.0);
        self.start_tip = Some(tip);
        // From a local: copying the stored field back at once would wait on the store.
        let error = self.error_of(tip, angles, settings);
        self.error = error;
        self.best = error;
        self.attempt_best = error.score;
        self.attempt_start_best = error.score;
        self.fruitless = 0;
        self.window_best = error.score;
        self.window_iterations = 0;
        self.out_of_reach = out_of_reach_of(chain, self.reach, target);
        self.side = self.bend.sign(chain.base, target, self.side);
        self.narrow = settings.constraints && self.narrow_to_side(chain);
        self.pulled = false;
        self.pull_lost = false;
        self.aim_deferred = false;
        self.bend_point = if chain.len() > 2 {
            self.bend.point(self.side, chain.base, target, self.reach)
        } else {
            None
        };
        self.mirror_first = self.bend_point.is_some()
            && !on_side(self.side, chain.base, target, self.pivots[chain.len() / 2]);
        // A pose that meets the goals but bends the other way than asked (the bend just
        // changed) is not done: a two-joint chain's middle angle has the other sign, a
        // longer chain's middle joint lies on the other side.
        let bent_as_asked = !self.mirror_first && !self.two_joints_bent_wrong(chain, angles);
        self.status = if error.met && bent_as_asked {
            self.note_reached(chain, tip, angles);
            RunStatus::Reached
        } else {
            RunStatus::Moving
        };
        Ok(self.status)
    }

    fn iterate(
        &mut self,
        chain: &Chain,
        angles: &mut [f64],
        settings: &SolverSettings,
    ) -> RunStatus {
        if self.status.is_finished() {
            return self.status;
        }
        if self.narrow
            && let Some(narrowed) = self.narrowed.take()
        {
            // Taken out for the iteration and put back: the run's own state is borrowed
            // mutably beside it.
            let status = self.iterate_on(&narrowed, angles, settings);
            self.narrowed = Some(narrowed);
            return status;
        }
        self.iterate_on(chain, angles, settings)
    }

    fn set_bend(&mut self, bend: Bend) {
        if bend == Bend::Free {
            self.side = 0.0;
        }
        self.bend = bend;
    }

    fn bend_sign(&self) -> f64 {
        self.side
    }

    fn target(&self) -> Point {
        self.target
    }

    fn iterations(&self) -> u32 {
        self.iterations
    }

    fn distance(&self) -> f64 {
        self.error.position
    }

    fn best_distance(&self) -> f64 {
        self.best.position
    }

    fn angle_error(&self) -> f64 {
        self.error.angle
    }

    fn best_angle_error(&self) -> f64 {
        self.best.angle
    }

    fn set_aim(&mut self, aim: Option<Aim>) {
        self.aim = aim;
    }

    fn set_posture(&mut self, posture: Option<&Posture>) {
        // A weight of 0 (or NaN) pulls nothing: kept as no posture, so that nothing waits
        // on a pull that cannot move.
        let posture = posture.filter(|p| p.weight > 0.0);
        match (posture, &mut self.posture) {
            (Some(new), Some(own)) => own.clone_from(new),
            (new, own) => *own = new.cloned(),
        }
    }

    fn best_angles(&self) -> &[f64] {
        &self.best_angles
    }

    fn status(&self) -> RunStatus {
        self.status
    }

    fn restarts(&self) -> u32 {
        self.restarts
    }

    fn damping_used(&self) -> f64 {
        self.scratch.damping2().sqrt()
    }
}

impl Run {
    /// The bend it was last given.
    pub(super) fn bend(&self) -> Bend {
        self.bend
    }

    /// The aim it was last given.
    pub(super) fn aim(&self) -> Option<Aim> {
        self.aim
    }

    /// The posture it pulls towards, if any.
    pub(super) fn posture(&self) -> Option<&Posture> {
        self.posture.as_ref()
    }

    /// The pose this run started from (the chain's joints of it).
    pub(super) fn start_angles(&self) -> &[f64] {
        &self.start_angles
    }

    /// The state a new run takes over from the one before it: whether that one was still
    /// moving, and its restarts (a run started on a moving one goes on with its restarts:
    /// see [`start`](Solve::start)). For a run that was solved elsewhere (in lanes).
    pub(super) fn follow_on(&mut self, moving: bool, restarts: u32) {
        self.status = if moving {
            RunStatus::Moving
        } else {
            RunStatus::Reached
        };
        self.restarts = restarts;
    }

    /// This run as it stands at the end of a first `attempt` made elsewhere (in lanes),
    /// then on as [`iterate`](Solve::iterate) goes on there: a restart from another pose
    /// (into `angles`), or the run's end. Its state is then what the same run has here
    /// after the same iterations, so that it goes on bit for bit as it would have.
    pub(super) fn resume_attempt(
        &mut self,
        chain: &Chain,
        settings: &SolverSettings,
        attempt: &Attempt,
        angles: &mut [f64],
    ) -> RunStatus {
        let Attempt {
            start,
            target,
            iterations,
            best,
            best_distance,
            attempt_best,
            reason,
        } = *attempt;
        if self.start(chain, start, target, settings).is_err() {
            return self.status;
        }
        // Past the first iteration: no Jacobian from the start to reuse.
        self.start_tip = None;
        self.iterations = iterations;
        self.attempt_iterations = iterations;
        self.best = Error {
            score: best_distance,
            position: best_distance,
            angle: 0.0,
            met: best_distance <= settings.threshold,
        };
        self.best_angles.copy_from_slice(&best[..chain.len()]);
        self.attempt_best = attempt_best;
        self.status = RunStatus::Moving;
        self.attempt_over(chain, angles, settings, reason)
    }

    /// One iteration on `chain` (the run's own narrowed copy for a two-joint chain bent one
    /// way): see [`Solve::iterate`].
    #[inline]
    fn iterate_on(
        &mut self,
        chain: &Chain,
        angles: &mut [f64],
        settings: &SolverSettings,
    ) -> RunStatus {
        let (tip, error) = self.measure_pose(chain, angles, settings);
        // A two-joint chain that meets the goals bent the other way than asked gets one
        // step (the exact pose bent as asked, where the limits allow it) before it is done.
        let rebend = self.iterations == 0 && self.two_joints_bent_wrong(chain, angles);
        if error.met && !rebend {
            return self.met(chain, angles, settings, tip);
        }
        if std::mem::take(&mut self.pulled) {
            self.pull_lost = true;
        }
        // Out of reach the position's optimum is the straight chain, which leaves the last
        // link no choice of angle: the position decides.
        if settings.stall_window > 0
            && self.out_of_reach > settings.threshold
            && error.position - self.out_of_reach
                <= OPTIMAL_SHARE * (self.reach + self.out_of_reach)
        {
            return self.end(angles, EndReason::OutOfReach);
        }
        if self.attempt_iterations >= settings.max_iterations {
            return self.attempt_over(chain, angles, settings, EndReason::IterationCap);
        }
        let tip = if settings.method.backs_off() {
            match self.back_off(chain, angles, error, tip) {
                Some(tip) => tip,
                None => return self.attempt_over(chain, angles, settings, EndReason::Stalled),
            }
        } else {
            tip
        };
        if self.window_stalled(settings) {
            return self.attempt_over(chain, angles, settings, EndReason::Stalled);
        }
        let motion = self.step_once(chain, angles, settings, tip, false);
        if settings.stall_window > 0 && motion < STILL_MOTION {
            return self.attempt_over(chain, angles, settings, EndReason::Stalled);
        }
        self.status
    }

    /// The tip and the error at `angles` (the first iteration from the start pose reuses the
    /// Jacobian the start evaluated there), noted as the run's and, where it is the best so
    /// far, as its best.
    #[inline]
    fn measure_pose(
        &mut self,
        chain: &Chain,
        angles: &mut [f64],
        settings: &SolverSettings,
    ) -> (Point, Error) {
        let mut start_tip = self.start_tip.take();
        if std::mem::take(&mut self.mirror_first) {
            mirror_across(chain, self.target, settings.constraints, angles);
            start_tip = None;
        }
        // The caller left the start pose as it was.
        let tip = match start_tip {
            Some(tip) if angles[..self.start_angles.len()] == self.start_angles[..] => tip,
            _ => chain.jacobian(angles, &mut self.pivots, &mut self.columns),
        };
        let error = self.error_of(tip, angles, settings);
        self.error = error;
        if error.score < self.best.score {
            self.best = error;
            self.best_angles.copy_from_slice(angles);
        }
        self.attempt_best = self.attempt_best.min(error.score);
        (tip, error)
    }

    /// An iteration that found the goals met at `angles` (tip `tip`). With a posture, a
    /// reached run goes on while the pull still moves the joints (within its iteration cap),
    /// with no stall rule: the goals are met already. The pull starts only here, so that it
    /// never slows the reaching, and stops for good if it ever takes the goals out of their
    /// thresholds.
    #[inline]
    fn met(
        &mut self,
        chain: &Chain,
        angles: &mut [f64],
        settings: &SolverSettings,
        tip: Point,
    ) -> RunStatus {
        let pulls = self.posture.is_some() || self.bend_point.is_some();
        if !pulls
            || self.pull_lost
            || self.scratch.posture_motion() <= POSTURE_SETTLED
            || self.attempt_iterations >= settings.max_iterations
        {
            self.status = RunStatus::Reached;
            self.note_reached(chain, tip, angles);
            return self.status;
        }
        self.pulled = true;
        self.step_once(chain, angles, settings, tip, true);
        self.status
    }

    /// Levenberg–Marquardt: where the last step made things worse (`error` above the
    /// accepted pose's), it is undone and the next step goes from the last good pose with
    /// more damping, which turns the step towards plain gradient descent; else the pose is
    /// accepted and the damping eased. Returns the tip the step goes from, `None` where the
    /// damping passed its most (the attempt has stalled).
    #[inline]
    fn back_off(
        &mut self,
        chain: &Chain,
        angles: &mut [f64],
        error: Error,
        tip: Point,
    ) -> Option<Point> {
        let reach2 = self.reach * self.reach;
        if error.score > self.accepted_error.score {
            angles.copy_from_slice(&self.accepted);
            self.error = self.accepted_error;
            self.boost = (self.boost * 10.0).max(MIN_BOOST * reach2);
            if self.boost > MAX_BOOST * reach2 {
                return None;
            }
            return Some(chain.jacobian(angles, &mut self.pivots, &mut self.columns));
        }
        self.accepted_error = error;
        self.accepted.copy_from_slice(angles);
        self.boost = if self.boost > MIN_BOOST * reach2 {
            self.boost / 3.0
        } else {
            0.0
        };
        Some(tip)
    }

    /// The stall rule, over windows of `stall_window` iterations: whether the attempt
    /// gained too little over the window that this iteration fills.
    #[inline]
    fn window_stalled(&mut self, settings: &SolverSettings) -> bool {
        if settings.stall_window == 0 {
            return false;
        }
        self.window_iterations += 1;
        if self.window_iterations >= settings.stall_window {
            if self.attempt_best > self.window_best * (1.0 - stall_improvement(settings)) {
                return true;
            }
            self.window_best = self.attempt_best;
            self.window_iterations = 0;
        }
        false
    }

    /// Notes that the run reached at `angles`, whose tip is `tip` and whose Jacobian
    /// `pivots` and `columns` hold (see `reached_tip`).
    fn note_reached(&mut self, chain: &Chain, tip: Point, angles: &[f64]) {
        let n = chain.len();
        if self.reached_angles.len() != n || angles.len() < n {
            return;
        }
        self.reached_tip = Some(tip);
        self.reached_angles.copy_from_slice(&angles[..n]);
        for (length, link) in self.reached_lengths.iter_mut().zip(&chain.links) {
            *length = link.length;
        }
    }

    /// Whether `pivots` and `columns` hold the Jacobian of `chain` at `angles`, as the run
    /// that reached left them: the same angles and lengths bit for bit, and the same base
    /// (the first pivot is the base).
    fn reached_here(&self, chain: &Chain, angles: &[f64]) -> bool {
        let n = chain.len();
        fn bits(v: &[f64]) -> impl Iterator<Item = u64> + '_ {
            v.iter().map(|x| x.to_bits())
        }
        angles.len() >= n
            && bits(&self.reached_angles).eq(bits(&angles[..n]))
            && bits(&self.reached_lengths).eq(chain.links.iter().map(|l| l.length.to_bits()))
            && self.pivots.first().is_some_and(|p| {
                [p.x, p.y].map(f64::to_bits) == [chain.base.x, chain.base.y].map(f64::to_bits)
            })
    }

    /// One iteration of the attempt's rule from the pose whose tip is `tip` (its pivots and
    /// Jacobian evaluated), with the posture's pull if `pull`; returns the largest change.
    fn step_once(
        &mut self,
        chain: &Chain,
        angles: &mut [f64],
        settings: &SolverSettings,
        tip: Point,
        pull: bool,
    ) -> f64 {
        let step = Step {
            chain,
            settings,
            target: self.target,
            tip,
            reach: self.reach,
            boost: self.boost,
            first: self.iterations == 0,
            out_of_reach: self.out_of_reach,
            pivots: &self.pivots,
            columns: &self.columns,
            side: self.side,
            // Deferred, the aim waits for the position (see `attempt_over`).
            aim: self
                .aim
                .filter(|_| !self.aim_deferred || self.error.position <= settings.threshold),
            posture: self.posture.as_ref().filter(|_| pull),
            bend_point: self.bend_point.filter(|_| pull),
        };
        let motion = methods::step(self.attempt_rule, &step, &mut self.scratch, angles);
        self.iterations += 1;
        self.attempt_iterations += 1;
        motion
    }

    /// The error of a pose whose tip is `tip`: see [`Error`].
    fn error_of(&self, tip: Point, angles: &[f64], settings: &SolverSettings) -> Error {
        let position = tip.distance(self.target);
        let threshold = settings.threshold;
        let Some(aim) = self.aim else {
            return Error {
                score: position,
                position,
                angle: 0.0,
                met: position <= threshold,
            };
        };
        let angle = wrap_angle(aim.heading - angles.iter().sum::<f64>()).abs();
        let excess = (angle - aim.threshold).max(0.0);
        // Position first: any pose short of the position's threshold scores above it, by its
        // distance; any pose within it scores below, by its angle's excess (mapped from
        // [0, π] onto [0, threshold]), so that each phase's progress reads as relative
        // improvement to the stall rule.
        let score = if position > threshold {
            threshold + position
        } else {
            threshold * excess / std::f64::consts::PI
        };
        Error {
            score,
            position,
            angle,
            met: position <= threshold && excess == 0.0,
        }
    }

    fn end(&mut self, angles: &mut [f64], reason: EndReason) -> RunStatus {
        angles[..self.best_angles.len()].copy_from_slice(&self.best_angles);
        self.error = self.best;
        self.status = RunStatus::BestEffort(reason);
        self.status
    }
}

/// How far a pose is from the goals: the position's distance, world units; the angle's,
/// radians (0 without an aim); the score the run ranks poses by (the distance alone
/// without an aim; see `error_of`); and whether both goals are met.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Error {
    score: f64,
    position: f64,
    angle: f64,
    met: bool,
}

impl Error {
    const ZERO: Self = Self {
        score: 0.0,
        position: 0.0,
        angle: 0.0,
        met: true,
    };
    const WORST: Self = Self {
        score: f64::INFINITY,
        position: f64::INFINITY,
        angle: 0.0,
        met: false,
    };
}

/// A reached run with a posture ends once the pull moves no joint by more than this in an
/// iteration, radians.
pub const POSTURE_SETTLED: f64 = 1e-4;

/// Beyond the ring the links can reach, restarts end after this many attempts in a row that
/// found no nearer pose.
const FRUITLESS_ATTEMPTS: u32 = 2;

/// A tip this near the ring's bound (as a share of reach + bound) is as near an out-of-reach
/// target as a pose can be, to rounding.
pub(super) const OPTIMAL_SHARE: f64 = 1e-9;

/// How far `target` is from the ring the chain's tip can reach with every joint free: 0
/// inside it, else the distance no pose can beat (a lower bound under limits too).
pub fn out_of_reach(chain: &Chain, target: Point) -> f64 {
    out_of_reach_of(chain, chain.reach(), target)
}

/// [`out_of_reach`] for a chain whose reach is `reach`.
fn out_of_reach_of(chain: &Chain, reach: f64, target: Point) -> f64 {
    let inner = inner_reach(chain, reach);
    let d = chain.base.distance(target);
    (d - reach).max(inner - d).max(0.0)
}

/// `target` as a run takes it: within [`MAX_COORDINATE`] (so not NaN), else refused.
pub(super) fn check_target(target: Point) -> Result<(), BadTarget> {
    if target.x.abs() <= MAX_COORDINATE && target.y.abs() <= MAX_COORDINATE {
        Ok(())
    } else {
        Err(BadTarget {
            x: target.x,
            y: target.y,
        })
    }
}

/// The restarts a run with `settings` takes over from the run before it, which had made
/// `restarts` and was still `moving` (see [`Run::start`](Solve::start)).
pub(super) fn carried_restarts(moving: bool, restarts: u32, settings: &SolverSettings) -> u32 {
    if moving {
        restarts.min(settings.restarts.saturating_sub(1))
    } else {
        0
    }
}

/// The nearest a target may be to the base of `chain` (whose reach is `reach`) and be
/// reached: 0 where the links fold back onto the base.
pub(super) fn inner_reach(chain: &Chain, reach: f64) -> f64 {
    let longest = chain.links.iter().fold(0.0f64, |m, l| m.max(l.length));
    (2.0 * longest - reach).max(0.0)
}

/// The relative improvement a stall window must show (see [`ANIMATED_STALL_SHARE`]).
fn stall_improvement(settings: &SolverSettings) -> f64 {
    if settings.step_fraction >= 1.0 {
        return STALL_IMPROVEMENT;
    }
    let window = i32::try_from(settings.stall_window).unwrap_or(i32::MAX);
    let healthy = 1.0 - (1.0 - settings.step_fraction).powi(window);
    (ANIMATED_STALL_SHARE * healthy).max(STALL_IMPROVEMENT)
}

mod attempt;
#[cfg(test)]
mod tests;
