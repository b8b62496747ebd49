//! The iterative Jacobian solvers: the report's pseudo-inverse with clamping, and two
//! stronger methods built on it.
//!
//! One [`Run`] is one attempt to reach one target: it is started at each retarget and then
//! advanced one iteration at a time, so a caller can spread it over frames (the scene) or
//! run it to the end (the command line, tests, benchmark). Each iteration:
//!
//! 1. forward kinematics gives the end effector E and every pivot Pᵢ;
//! 2. the distance D = |T − E| is compared with the best seen (whose pose is remembered),
//!    with the threshold, the iteration cap and the stall checks;
//! 3. the Jacobian's columns are Jᵢ = (0, 0, −1) × (E − Pᵢ);
//! 4. Δθ = J⁺ ΔE with ΔE = step_fraction × (T − E) and the damped right inverse
//!    J⁺ = Jᵀ (J Jᵀ + λ² I)⁻¹. The report writes (JᵀJ)⁻¹Jᵀ, but JᵀJ is n×n of rank at most
//!    2 and has no inverse; the right inverse is the Moore–Penrose inverse when J has full
//!    row rank, and λ = 0 gives exactly that;
//! 5. θ ← θ + Δθ, each angle then held in its limits when constraints are on.
//!
//! The [`Method`]s differ in steps 4 and 5 (see there). A run that ends short of the
//! threshold leaves the chain in the best pose it saw. No iteration allocates: the scratch
//! buffers are sized when a run starts.

use super::chain::{Chain, MAX_COORDINATE, Point};

/// How each iteration turns the error into joint updates.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "bevy", derive(bevy::reflect::Reflect))]
pub enum Method {
    /// The report's method: constant damping (0 in its preset), then every angle clamped
    /// into its limits. A clamped joint's share of the step is simply lost.
    Report,
    /// Damped least squares whose damping adapts to the pose: λ grows from 0 to `damping`
    /// as the smallest singular value of J falls below a quarter of the reach, and each
    /// iteration's task step and joint step are bounded, so full steps converge in a few
    /// iterations without vibrating. Limits are clamped as in `Report`.
    Dls,
    /// `Dls` plus limits handled in the solve: a joint that the step would push past its
    /// limit is held there and removed from the Jacobian, and the step is solved again with
    /// the other joints, in the same iteration; a held joint is freed again when the step
    /// would move it back inside. A run that stalls makes more attempts (up to
    /// `restarts`): one with plain clamping from its start pose, so that it is never worse
    /// than `Dls`, then from pseudo-random in-limit poses; it keeps the best of all.
    #[default]
    LimitAware,
}

impl Method {
    /// Every method, in the order people read about them.
    pub const ALL: [Self; 3] = [Self::Report, Self::Dls, Self::LimitAware];

    /// The name used on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            Self::Report => "report",
            Self::Dls => "dls",
            Self::LimitAware => "limit-aware",
        }
    }

    /// The method called `name`, if any.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.name() == name)
    }
}

/// Written by its name (`"limit-aware"`), as people type it in arm files.
impl serde::Serialize for Method {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.serialize_str(self.name())
    }
}

impl<'de> serde::Deserialize<'de> for Method {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let name = String::deserialize(deserializer)?;
        Self::from_name(&name).ok_or_else(|| {
            let names: Vec<&str> = Self::ALL.iter().map(|m| m.name()).collect();
            serde::de::Error::custom(format!("unknown method {name:?}: use {}", names.join(", ")))
        })
    }
}

/// The knobs of the solver. Lengths are in world units.
///
/// The one settings type of the crate: the command line, the benchmark, the plugin's
/// [`IkChain`](crate::plugin) and arm files (its `solver` section, in RON) all take it.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
#[cfg_attr(feature = "bevy", derive(bevy::reflect::Reflect))]
pub struct SolverSettings {
    /// The update rule.
    pub method: Method,
    /// Damping. `Report`: the constant λ, world units (0 is the report's undamped method).
    /// `Dls` and `LimitAware`: the largest λ the adaptive damping reaches, as a share of the
    /// chain's reach, so that the same setting suits a chain of any size.
    pub damping: f64,
    /// Fraction of the remaining error asked of each iteration (the report's 1/100), in (0, 1].
    pub step_fraction: f64,
    /// A run ends reached when the distance is at or below this, world units.
    pub threshold: f64,
    /// A run ends best effort after this many iterations (the report's 10,000); for
    /// `LimitAware` this bounds each attempt, so a run does at most
    /// (`restarts` + 1) × `max_iterations`.
    pub max_iterations: u32,
    /// A run ends best effort (stalled) when its best distance has improved by less than
    /// [`STALL_IMPROVEMENT`] (relative) over this many iterations — at a step fraction below
    /// 1, by less than [`ANIMATED_STALL_SHARE`] of what a healthy run gains — or as soon as
    /// the joints stop moving ([`STILL_MOTION`]); 0 turns both checks off.
    pub stall_window: u32,
    /// Whether joint limits are applied.
    pub constraints: bool,
    /// `LimitAware` only: how many more attempts a run may make after one stalls or reaches
    /// the cap (the first with plain clamping from the start pose, then from other poses).
    pub restarts: u32,
}

/// The relative improvement of the best distance that a stall window must show.
pub const STALL_IMPROVEMENT: f64 = 1e-6;

/// An animated run (step fraction f < 1) must do better: a healthy one shrinks its distance
/// by about f each iteration, 1 − (1 − f)^window over a window (87 % over the scene's 200
/// iterations at 1/100), and one that gains less than this share of that is crawling along
/// its limits into a local minimum. It ends its attempt there, which in the scene starts
/// the full-step search. (Measured on 2,000 reachable targets of the report's arm: the
/// slowest tenth of runs went from 1,900 visible iterations or more to 940, the slowest
/// hundredth from 7,900 to 1,600, with the same targets reached.)
pub const ANIMATED_STALL_SHARE: f64 = 0.1;

/// A run whose largest joint change in one iteration falls below this (radians) has come to
/// rest short of its target (held by limits, or the best it can do) and ends as stalled.
pub const STILL_MOTION: f64 = 1e-10;

/// Adaptive damping starts when J's smallest singular value falls below this share of the
/// chain's reach.
const SINGULAR_REGION: f64 = 0.25;

/// `Dls` and `LimitAware` ask at most this share of the reach of one iteration…
const MAX_TASK_STEP: f64 = 0.5;

/// …and turn no joint by more than this in one iteration, radians.
const MAX_JOINT_STEP: f64 = 0.5;

/// A rejected step (one that increased the distance) adds at least this damping, as a share
/// of reach², growing tenfold per rejection; accepted steps shrink it threefold.
const MIN_BOOST: f64 = 1e-4;

/// Damping beyond this share of reach² finds no descent: the run has stalled.
const MAX_BOOST: f64 = 1e8;

impl Default for SolverSettings {
    /// The best method at full steps: what the command line and benchmark use.
    fn default() -> Self {
        Self::for_method(Method::LimitAware)
    }
}

impl SolverSettings {
    /// The report's method exactly: undamped, 1/100 steps, clamping, 10,000 iterations and
    /// no stall detection.
    pub fn report() -> Self {
        Self {
            method: Method::Report,
            damping: 0.0,
            step_fraction: 0.01,
            threshold: 1e-3,
            max_iterations: 10_000,
            stall_window: 0,
            constraints: true,
            restarts: 0,
        }
    }

    /// These settings with full steps: what an animated run's search uses.
    fn at_full_steps(&self) -> Self {
        Self {
            step_fraction: 1.0,
            ..*self
        }
    }

    /// These settings with every out-of-range value mended (a NaN or negative damping or
    /// threshold becomes 0, the step fraction is kept in (0, 1], the default's if it is not
    /// a positive number), so that nothing typed into an inspector can break a run.
    pub fn mended(&self) -> Self {
        let non_negative = |v: f64| if v.is_finite() && v > 0.0 { v } else { 0.0 };
        let step_fraction = if self.step_fraction.is_finite() && self.step_fraction > 0.0 {
            self.step_fraction.min(1.0)
        } else {
            Self::default().step_fraction
        };
        Self {
            damping: non_negative(self.damping),
            step_fraction,
            threshold: non_negative(self.threshold),
            ..*self
        }
    }

    /// Each method's own preset: the report's for `Report`, full steps for the others.
    pub fn for_method(method: Method) -> Self {
        match method {
            Method::Report => Self::report(),
            Method::Dls | Method::LimitAware => Self {
                method,
                damping: 0.13,
                step_fraction: 1.0,
                threshold: 1e-3,
                max_iterations: 10_000,
                stall_window: 20,
                constraints: true,
                restarts: if method == Method::LimitAware { 12 } else { 0 },
            },
        }
    }
}

/// Why a run ended short of its threshold.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EndReason {
    /// The best distance stopped improving (an unreachable target, or stuck on limits).
    Stalled,
    /// The iteration cap was reached.
    IterationCap,
}

/// Where a run stands.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RunStatus {
    /// Still iterating towards the target.
    Moving,
    /// The distance fell to the threshold.
    Reached,
    /// The run ended short of the threshold; the chain shows the best pose seen.
    BestEffort(EndReason),
}

impl RunStatus {
    /// Whether the run has ended.
    pub fn is_finished(self) -> bool {
        self != Self::Moving
    }

    /// `"reached"`, `"best_effort"` or `"moving"`, as the command line prints it.
    pub fn name(self) -> &'static str {
        match self {
            Self::Moving => "moving",
            Self::Reached => "reached",
            Self::BestEffort(_) => "best_effort",
        }
    }
}

/// A target that cannot be solved for: not finite, or so far out (beyond
/// [`MAX_COORDINATE`]) that distances to it would overflow.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[error("target ({x}, {y}) is not a finite point within ±1e12 world units")]
pub struct BadTarget {
    /// The rejected x.
    pub x: f64,
    /// The rejected y.
    pub y: f64,
}

/// The state of one attempt to reach one target.
#[derive(Clone, Debug)]
pub struct Run {
    target: Point,
    iterations: u32,
    distance: f64,
    best_distance: f64,
    best_angles: Vec<f64>,
    status: RunStatus,
    window_best: f64,
    window_iterations: u32,
    restarts: u32,
    damping2_used: f64,
    reach: f64,
    attempt_rule: Method,
    attempt_iterations: u32,
    attempt_best: f64,
    start_angles: Vec<f64>,
    boost: f64,
    accepted_distance: f64,
    accepted: Vec<f64>,
    pivots: Vec<Point>,
    columns: Vec<Point>,
    held: Vec<bool>,
    deltas: Vec<f64>,
    /// The full-step search an animated `LimitAware` run makes when it stalls (kept so that
    /// its buffers are reused), and the pose it found, which the run then glides to.
    search: Option<Box<Run>>,
    search_angles: Vec<f64>,
    phase: Phase,
}

/// What an iteration of a run does: a Jacobian step, or, for an animated run that stalled,
/// a share of its full-step search, then the glide to the pose the search found.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    Stepping,
    /// Why the attempt before the search ended.
    Searching(EndReason),
    Gliding,
}

/// While gliding to a pose found by the search, no joint turns more than this per iteration,
/// radians (at 8 iterations a tick, 64 ticks a second: about 10 rad/s).
const GLIDE_STEP: f64 = 0.02;

/// An animated run's search takes this many of its full-step iterations for each iteration
/// of the run (1,024 a tick at the scene's 8), so that no tick pays for a whole search: the
/// median search (about 220 iterations) ends within the tick it starts in, a long one
/// (10,000) within ten ticks, while the arm holds still.
const SEARCH_CHUNK: u32 = 128;

impl Default for Run {
    fn default() -> Self {
        Self {
            target: Point::ZERO,
            iterations: 0,
            distance: 0.0,
            best_distance: 0.0,
            best_angles: Vec::new(),
            status: RunStatus::Reached,
            window_best: 0.0,
            window_iterations: 0,
            restarts: 0,
            damping2_used: 0.0,
            reach: 0.0,
            attempt_rule: Method::LimitAware,
            attempt_iterations: 0,
            attempt_best: 0.0,
            start_angles: Vec::new(),
            boost: 0.0,
            accepted_distance: f64::INFINITY,
            accepted: Vec::new(),
            pivots: Vec::new(),
            columns: Vec::new(),
            held: Vec::new(),
            deltas: Vec::new(),
            search: None,
            search_angles: Vec::new(),
            phase: Phase::Stepping,
        }
    }
}

impl Run {
    /// The target of this run, world units.
    pub fn target(&self) -> Point {
        self.target
    }

    /// Iterations (angle updates) done so far, over all restarts.
    pub fn iterations(&self) -> u32 {
        self.iterations
    }

    /// Distance from the end effector to the target at the last evaluation, world units.
    pub fn distance(&self) -> f64 {
        self.distance
    }

    /// Smallest distance seen in this run, world units.
    pub fn best_distance(&self) -> f64 {
        self.best_distance
    }

    /// The angles of the best pose seen, radians.
    pub fn best_angles(&self) -> &[f64] {
        &self.best_angles
    }

    /// Where the run stands.
    pub fn status(&self) -> RunStatus {
        self.status
    }

    /// How many times this run restarted from another pose.
    pub fn restarts(&self) -> u32 {
        self.restarts
    }

    /// Whether the run is searching at full steps for a better pose to glide to (an animated
    /// run that stalled); the arm holds still meanwhile.
    pub fn searching(&self) -> bool {
        matches!(self.phase, Phase::Searching(_))
    }

    /// The damping λ of the last iteration, world units.
    pub fn damping_used(&self) -> f64 {
        self.damping2_used.sqrt()
    }

    /// Starts a run from `angles` towards `target`. The scratch buffers are sized here, so
    /// that no iteration allocates.
    pub fn start(
        &mut self,
        chain: &Chain,
        angles: &[f64],
        target: Point,
        settings: &SolverSettings,
    ) -> Result<RunStatus, BadTarget> {
        if !(target.x.abs() <= MAX_COORDINATE && target.y.abs() <= MAX_COORDINATE) {
            return Err(BadTarget {
                x: target.x,
                y: target.y,
            });
        }
        let n = chain.len();
        self.pivots.resize(n, Point::ZERO);
        self.columns.resize(n, Point::ZERO);
        self.held.clear();
        self.held.resize(n, false);
        self.deltas.resize(n, 0.0);
        self.best_angles.clear();
        self.best_angles.extend_from_slice(&angles[..n]);
        self.accepted.clear();
        self.accepted.extend_from_slice(&angles[..n]);
        self.start_angles.clear();
        self.start_angles.extend_from_slice(&angles[..n]);
        self.accepted_distance = f64::INFINITY;
        self.boost = 0.0;
        self.attempt_rule = settings.method;
        self.attempt_iterations = 0;
        self.phase = Phase::Stepping;
        self.search_angles.clear();
        self.search_angles.extend_from_slice(&angles[..n]);
        self.target = target;
        self.iterations = 0;
        self.restarts = 0;
        self.damping2_used = 0.0;
        self.reach = chain.reach();
        self.distance = chain.tip(angles).distance(target);
        self.best_distance = self.distance;
        self.attempt_best = self.distance;
        self.window_best = self.distance;
        self.window_iterations = 0;
        self.status = if self.distance <= settings.threshold {
            RunStatus::Reached
        } else {
            RunStatus::Moving
        };
        Ok(self.status)
    }

    /// Runs at most `budget` iterations; returns how many were done.
    pub fn advance(
        &mut self,
        chain: &Chain,
        angles: &mut [f64],
        settings: &SolverSettings,
        budget: u32,
    ) -> u32 {
        let before = self.iterations;
        for _ in 0..budget {
            if self.iterate(chain, angles, settings).is_finished() {
                break;
            }
        }
        self.iterations - before
    }

    /// Runs to the end (reached or best effort).
    pub fn finish(&mut self, chain: &Chain, angles: &mut [f64], settings: &SolverSettings) {
        while !self.iterate(chain, angles, settings).is_finished() {}
    }

    /// One iteration: evaluate the pose, end (or restart) the run if it should, else update
    /// `angles`.
    pub fn iterate(
        &mut self,
        chain: &Chain,
        angles: &mut [f64],
        settings: &SolverSettings,
    ) -> RunStatus {
        if self.status.is_finished() {
            return self.status;
        }
        match self.phase {
            Phase::Searching(reason) => return self.search_step(chain, angles, settings, reason),
            Phase::Gliding => return self.glide(chain, angles, settings),
            Phase::Stepping => {}
        }
        let tip = chain.jacobian(angles, &mut self.pivots, &mut self.columns);
        let distance = tip.distance(self.target);
        self.distance = distance;
        if distance < self.best_distance {
            self.best_distance = distance;
            self.best_angles.copy_from_slice(angles);
        }
        self.attempt_best = self.attempt_best.min(distance);
        if distance <= settings.threshold {
            self.status = RunStatus::Reached;
            return self.status;
        }
        if self.attempt_iterations >= settings.max_iterations {
            return self.attempt_over(chain, angles, settings, EndReason::IterationCap);
        }
        let mut tip = tip;
        if settings.method != Method::Report {
            let reach2 = self.reach * self.reach;
            if distance > self.accepted_distance {
                // The last step made things worse: undo it and step again from the last
                // good pose with more damping (Levenberg–Marquardt), which turns the step
                // towards plain gradient descent.
                angles.copy_from_slice(&self.accepted);
                self.distance = self.accepted_distance;
                self.boost = (self.boost * 10.0).max(MIN_BOOST * reach2);
                if self.boost > MAX_BOOST * reach2 {
                    return self.attempt_over(chain, angles, settings, EndReason::Stalled);
                }
                tip = chain.jacobian(angles, &mut self.pivots, &mut self.columns);
            } else {
                self.accepted_distance = distance;
                self.accepted.copy_from_slice(angles);
                self.boost = if self.boost > MIN_BOOST * reach2 {
                    self.boost / 3.0
                } else {
                    0.0
                };
            }
        }
        if settings.stall_window > 0 {
            self.window_iterations += 1;
            if self.window_iterations >= settings.stall_window {
                if self.attempt_best > self.window_best * (1.0 - stall_improvement(settings)) {
                    return self.attempt_over(chain, angles, settings, EndReason::Stalled);
                }
                self.window_best = self.attempt_best;
                self.window_iterations = 0;
            }
        }

        let motion = match self.attempt_rule {
            Method::Report => self.clamped_step(chain, angles, settings, tip, false),
            Method::Dls => self.clamped_step(chain, angles, settings, tip, true),
            Method::LimitAware if settings.constraints => {
                self.limit_aware_step(chain, angles, settings, tip)
            }
            Method::LimitAware => self.clamped_step(chain, angles, settings, tip, true),
        };
        self.iterations += 1;
        self.attempt_iterations += 1;
        if settings.stall_window > 0 && motion < STILL_MOTION {
            return self.attempt_over(chain, angles, settings, EndReason::Stalled);
        }
        self.status
    }

    /// The task step ΔE of this iteration, bounded for the adaptive methods.
    fn task_step(&self, settings: &SolverSettings, tip: Point, bounded: bool) -> Point {
        let e = (self.target - tip) * settings.step_fraction;
        let cap = MAX_TASK_STEP * self.reach;
        let len = e.length();
        if bounded && len > cap {
            e * (cap / len)
        } else {
            e
        }
    }

    /// λ² for this pose, Levenberg–Marquardt boost included: constant for `Report`,
    /// adaptive otherwise. (Squared throughout: no square root on the per-iteration path.)
    fn damping2(&self, settings: &SolverSettings, adaptive: bool, normal: Normal) -> f64 {
        if !adaptive {
            return settings.damping * settings.damping + self.boost;
        }
        adaptive_damping2(settings, self.reach, self.boost, normal)
    }

    /// `Report` and `Dls`: solve with every joint, then clamp. Returns the largest change.
    fn clamped_step(
        &mut self,
        chain: &Chain,
        angles: &mut [f64],
        settings: &SolverSettings,
        tip: Point,
        adaptive: bool,
    ) -> f64 {
        let e = self.task_step(settings, tip, adaptive);
        let normal = Normal::of(&self.columns, None);
        let lambda2 = self.damping2(settings, adaptive, normal);
        self.damping2_used = lambda2;
        let y = normal.solve(lambda2, e);
        let scale = if adaptive {
            step_scale(
                self.columns
                    .iter()
                    .fold(0.0, |largest: f64, j| largest.max(j.dot(y).abs())),
            )
        } else {
            1.0
        };
        let mut motion: f64 = 0.0;
        for ((angle, column), link) in angles.iter_mut().zip(&self.columns).zip(&chain.links) {
            let mut next = *angle + column.dot(y) * scale;
            if settings.constraints {
                next = link.limits.clamp(next);
            }
            motion = motion.max((next - *angle).abs());
            *angle = next;
        }
        motion
    }

    /// `LimitAware`: joints that the step would push past a limit are held there and
    /// dropped from the Jacobian; the step is solved again with the rest. Held joints stay
    /// held into the next iteration until a step would move them back inside.
    fn limit_aware_step(
        &mut self,
        chain: &Chain,
        angles: &mut [f64],
        settings: &SolverSettings,
        tip: Point,
    ) -> f64 {
        let e = self.task_step(settings, tip, true);
        let n = chain.len();
        let (reach, boost) = (self.reach, self.boost);
        // Equal-length views, so that the loops below index without bounds checks.
        let columns = &self.columns[..n];
        let held = &mut self.held[..n];
        let deltas = &mut self.deltas[..n];
        let angles = &mut angles[..n];
        let links = &chain.links[..n];
        let mut scale = 1.0;
        let mut lambda2 = 0.0;
        // The held set carries over from the last iteration (a joint at its limit usually
        // stays there). Each pass holds the free joints the step would push past a limit,
        // or else frees the held ones it would move back inside; 2n + 1 passes bound it.
        for _ in 0..=2 * n {
            let normal = Normal::of(columns, Some(held));
            lambda2 = adaptive_damping2(settings, reach, boost, normal);
            let y = normal.solve(lambda2, e);
            // Each joint's change, then the factor that bounds the largest free one.
            let mut largest: f64 = 0.0;
            for i in 0..n {
                let delta = columns[i].dot(y);
                deltas[i] = delta;
                if !held[i] && delta.abs() > largest {
                    largest = delta.abs();
                }
            }
            scale = step_scale(largest);
            let mut changed = false;
            for i in 0..n {
                if !held[i] && !links[i].limits.contains(angles[i] + deltas[i] * scale) {
                    held[i] = true;
                    changed = true;
                }
            }
            if !changed {
                for i in 0..n {
                    if held[i] && links[i].limits.contains(angles[i] + deltas[i] * scale) {
                        held[i] = false;
                        changed = true;
                    }
                }
            }
            if !changed {
                break;
            }
        }
        self.damping2_used = lambda2;
        let mut motion: f64 = 0.0;
        for i in 0..n {
            // A held joint goes to the limit it was pushing against and stays there.
            let next = links[i].limits.clamp(angles[i] + deltas[i] * scale);
            let change = (next - angles[i]).abs();
            if change > motion {
                motion = change;
            }
            angles[i] = next;
        }
        motion
    }

    /// This attempt has stalled or used its iterations. `LimitAware` then tries again, up to
    /// `restarts` times: first with plain clamping from the run's start pose (so that it is
    /// never worse than clamping alone), then from pseudo-random in-limit poses; the run
    /// ends when none is left, in the best pose of all attempts.
    fn attempt_over(
        &mut self,
        chain: &Chain,
        angles: &mut [f64],
        settings: &SolverSettings,
        reason: EndReason,
    ) -> RunStatus {
        if settings.method != Method::LimitAware || self.restarts >= settings.restarts {
            return self.end(angles, reason);
        }
        if settings.step_fraction < 1.0 {
            return self.search_then_glide(chain, angles, settings, reason);
        }
        self.restarts += 1;
        if self.restarts == 1 && settings.constraints {
            angles.copy_from_slice(&self.start_angles);
            self.attempt_rule = Method::Dls;
        } else {
            restart_pose(
                chain,
                self.target,
                self.restarts,
                settings.constraints,
                angles,
            );
            self.attempt_rule = Method::LimitAware;
        }
        // Each attempt starts as a fresh run would.
        let distance = chain.tip(angles).distance(self.target);
        self.distance = distance;
        self.accepted_distance = f64::INFINITY;
        self.boost = 0.0;
        self.held.fill(false);
        self.attempt_best = distance;
        self.window_best = distance;
        self.window_iterations = 0;
        self.attempt_iterations = 0;
        if distance < self.best_distance {
            self.best_distance = distance;
            self.best_angles.copy_from_slice(angles);
        }
        if distance <= settings.threshold {
            self.status = RunStatus::Reached;
        }
        self.status
    }

    /// An animated run (step fraction < 1) does not replay its other attempts one slow step
    /// at a time: it runs them at full steps in a search of its own, from its start pose,
    /// [`SEARCH_CHUNK`] iterations at a time, and if that finds a better pose the arm glides
    /// there in joint space.
    fn search_then_glide(
        &mut self,
        chain: &Chain,
        angles: &mut [f64],
        settings: &SolverSettings,
        reason: EndReason,
    ) -> RunStatus {
        let full = settings.at_full_steps();
        let search = self.search.get_or_insert_with(Box::default);
        self.search_angles.copy_from_slice(&self.start_angles);
        // The target was checked when this run started.
        let _ = search.start(chain, &self.search_angles, self.target, &full);
        self.phase = Phase::Searching(reason);
        self.search_step(chain, angles, settings, reason)
    }

    /// One share of the search; when it is over, the glide to what it found (if better).
    fn search_step(
        &mut self,
        chain: &Chain,
        angles: &mut [f64],
        settings: &SolverSettings,
        reason: EndReason,
    ) -> RunStatus {
        let full = settings.at_full_steps();
        let Some(search) = self.search.as_mut() else {
            // Not reached: the search is made before the phase is set.
            self.phase = Phase::Stepping;
            return self.end(angles, reason);
        };
        let done = search.advance(chain, &mut self.search_angles, &full, SEARCH_CHUNK);
        self.iterations = self.iterations.saturating_add(done);
        self.restarts = search.restarts();
        if !search.status().is_finished() {
            return self.status;
        }
        if search.best_distance() < self.best_distance {
            self.search_angles.copy_from_slice(search.best_angles());
            self.phase = Phase::Gliding;
            return self.status;
        }
        self.phase = Phase::Stepping;
        self.end(angles, reason)
    }

    /// One step of the glide to the pose the search found.
    fn glide(&mut self, chain: &Chain, angles: &mut [f64], settings: &SolverSettings) -> RunStatus {
        let largest = angles
            .iter()
            .zip(&self.search_angles)
            .map(|(a, g)| (g - a).abs())
            .fold(0.0, f64::max);
        if largest <= GLIDE_STEP {
            angles.copy_from_slice(&self.search_angles);
        } else {
            let share = GLIDE_STEP / largest;
            for (a, g) in angles.iter_mut().zip(&self.search_angles) {
                *a += (g - *a) * share;
            }
        }
        self.iterations = self.iterations.saturating_add(1);
        self.distance = chain.tip(angles).distance(self.target);
        if largest > GLIDE_STEP {
            return self.status;
        }
        self.phase = Phase::Stepping;
        // The search's pose is the best of the run.
        self.best_distance = self.distance;
        self.best_angles.copy_from_slice(angles);
        self.status = if self.distance <= settings.threshold {
            RunStatus::Reached
        } else {
            RunStatus::BestEffort(EndReason::Stalled)
        };
        self.status
    }

    fn end(&mut self, angles: &mut [f64], reason: EndReason) -> RunStatus {
        angles[..self.best_angles.len()].copy_from_slice(&self.best_angles);
        self.distance = self.best_distance;
        self.status = RunStatus::BestEffort(reason);
        self.status
    }
}

/// J Jᵀ over the joints not held: [[a, b], [b, c]].
#[derive(Clone, Copy, Debug)]
struct Normal {
    a: f64,
    b: f64,
    c: f64,
}

impl Normal {
    fn of(columns: &[Point], held: Option<&[bool]>) -> Self {
        let (mut a, mut b, mut c) = (0.0, 0.0, 0.0);
        for (i, j) in columns.iter().enumerate() {
            if held.is_some_and(|h| h[i]) {
                continue;
            }
            a += j.x * j.x;
            b += j.x * j.y;
            c += j.y * j.y;
        }
        Self { a, b, c }
    }

    /// The smaller eigenvalue if it is below `limit`, else `None`; the square root is taken
    /// only in the first case.
    fn smallest_eigenvalue_below(self, limit: f64) -> Option<f64> {
        let mean = 0.5 * (self.a + self.c);
        let h = 0.5 * (self.a - self.c);
        let gap2 = h * h + self.b * self.b;
        // mean − √gap2 < limit  ⇔  mean − limit < 0, or (mean − limit)² < gap2.
        let over = mean - limit;
        (over < 0.0 || over * over < gap2).then(|| (mean - gap2.sqrt()).max(0.0))
    }

    /// y = (J Jᵀ + λ² I)⁻¹ e. Where that is singular (the straight chain with λ = 0) a
    /// damping of one millionth of the trace is added, so the step stays finite.
    fn solve(self, lambda2: f64, e: Point) -> Point {
        let trace = self.a + self.c;
        let mut lambda2 = lambda2;
        let mut det = (self.a + lambda2) * (self.c + lambda2) - self.b * self.b;
        if det.is_nan() || det <= 1e-12 * trace * trace {
            // 1e-150 rather than the smallest f64: its square (the determinant when the
            // trace is 0, every joint held with no damping) must not underflow to 0.
            lambda2 += 1e-6 * trace + 1e-150;
            det = (self.a + lambda2) * (self.c + lambda2) - self.b * self.b;
        }
        let (a, c) = (self.a + lambda2, self.c + lambda2);
        let inv = 1.0 / det;
        Point::new(
            (c * e.x - self.b * e.y) * inv,
            (a * e.y - self.b * e.x) * inv,
        )
    }
}

/// The adaptive λ² for a chain of `reach` at a pose whose J Jᵀ is `normal`: 0 away from
/// singular poses, growing to `settings.damping`² · reach² at a singular one; plus `boost`.
fn adaptive_damping2(settings: &SolverSettings, reach: f64, boost: f64, normal: Normal) -> f64 {
    let reach2 = reach * reach;
    let region2 = SINGULAR_REGION * SINGULAR_REGION * reach2;
    // Away from singular poses (the common case) no square root is taken.
    let share = match normal.smallest_eigenvalue_below(region2) {
        Some(smallest) => (1.0 - smallest / region2).max(0.0),
        None => 0.0,
    };
    settings.damping * settings.damping * reach2 * share + boost
}

/// y = (J Jᵀ + λ² I)⁻¹ e for the 2×n Jacobian whose columns are `columns`; Δθᵢ = Jᵢ · y.
pub fn damped_right_inverse(columns: &[Point], damping: f64, e: Point) -> Point {
    Normal::of(columns, None).solve(damping * damping, e)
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

/// The factor (≤ 1) that brings a step whose largest joint change is `largest` within
/// [`MAX_JOINT_STEP`].
fn step_scale(largest: f64) -> f64 {
    if largest > MAX_JOINT_STEP {
        MAX_JOINT_STEP / largest
    } else {
        1.0
    }
}

/// A pseudo-random in-limit pose for restart number `k`, the same for the same target and
/// `k` (so runs are reproducible). Unlimited joints draw from [−π, π].
fn restart_pose(chain: &Chain, target: Point, k: u32, constraints: bool, angles: &mut [f64]) {
    let mut state = target.x.to_bits()
        ^ target.y.to_bits().rotate_left(29)
        ^ (u64::from(k) << 48)
        ^ 0x9E37_79B9_7F4A_7C15;
    for (angle, link) in angles.iter_mut().zip(&chain.links) {
        // xorshift64*
        state ^= state >> 12;
        state ^= state << 25;
        state ^= state >> 27;
        let unit = (state.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64;
        let (lo, hi) = if constraints {
            (
                link.limits.min.max(-std::f64::consts::PI),
                link.limits.max.min(std::f64::consts::PI),
            )
        } else {
            (-std::f64::consts::PI, std::f64::consts::PI)
        };
        *angle = if lo <= hi {
            lo + unit * (hi - lo)
        } else {
            link.limits.clamp(0.0)
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arm_file::ArmFile;

    fn report_arm(constrained: bool) -> Chain {
        let mut chain = ArmFile::builtin().chain();
        if !constrained {
            for l in &mut chain.links {
                l.limits = crate::ik::Limits::FREE;
            }
        }
        chain
    }

    fn solve(chain: &Chain, settings: &SolverSettings, target: Point) -> (Run, Vec<f64>) {
        let mut angles = vec![0.0; chain.len()];
        let mut run = Run::default();
        run.start(chain, &angles, target, settings).unwrap();
        run.finish(chain, &mut angles, settings);
        (run, angles)
    }

    #[test]
    fn right_inverse_is_an_inverse_at_a_regular_pose() {
        let chain = report_arm(false);
        let angles = [0.1, -0.7, -1.2, 0.4, -0.3];
        let mut pivots = [Point::ZERO; 5];
        let mut columns = [Point::ZERO; 5];
        chain.jacobian(&angles, &mut pivots, &mut columns);
        // J · J⁺ applied to each unit vector must give it back.
        for e in [Point::new(1.0, 0.0), Point::new(0.0, 1.0)] {
            let y = damped_right_inverse(&columns, 0.0, e);
            let mut back = Point::ZERO;
            for j in &columns {
                back += *j * j.dot(y);
            }
            assert!(back.distance(e) < 1e-9, "J J⁺ e = {back:?}, e = {e:?}");
        }
    }

    #[test]
    fn singular_pose_gives_a_finite_step() {
        let chain = report_arm(false);
        let mut pivots = [Point::ZERO; 5];
        let mut columns = [Point::ZERO; 5];
        chain.jacobian(&[0.0; 5], &mut pivots, &mut columns);
        let y = damped_right_inverse(&columns, 0.0, Point::new(0.3, -0.2));
        assert!(y.is_finite(), "{y:?}");
    }

    #[test]
    fn every_joint_held_without_damping_gives_a_finite_step() {
        // The limit-aware step with every joint held solves with J Jᵀ = 0; undamped, that
        // once gave NaN (0 · ∞), which clamping turned into a jump to the rest pose. Now
        // y is finite and along e, so each held joint's Jᵢ · y points the way it pushes.
        let e = Point::new(0.3, -0.2);
        let y = Normal {
            a: 0.0,
            b: 0.0,
            c: 0.0,
        }
        .solve(0.0, e);
        assert!(y.is_finite(), "{y:?}");
        assert!(y.dot(e) > 0.0, "{y:?}");
        assert!(
            (y.x * e.y - y.y * e.x).abs() <= 1e-12 * y.length() * e.length(),
            "{y:?}"
        );
    }

    #[test]
    fn every_method_reaches_a_reachable_target_within_limits() {
        let chain = report_arm(true);
        let target = Point::new(-1.0, 1.5);
        for method in Method::ALL {
            let settings = SolverSettings::for_method(method);
            // Bent a little: the undamped report method cannot leave the straight
            // (singular) rest pose towards a target below the tip.
            let mut angles = [0.0, -0.2, -0.4, -0.2, 0.0];
            let mut run = Run::default();
            run.start(&chain, &angles, target, &settings).unwrap();
            while !run.iterate(&chain, &mut angles, &settings).is_finished() {
                for (a, l) in angles.iter().zip(&chain.links) {
                    assert!(
                        l.limits.contains(*a),
                        "{method:?}: {a} outside {:?}",
                        l.limits
                    );
                }
            }
            assert_eq!(run.status(), RunStatus::Reached, "{method:?}");
            assert!(chain.tip(&angles).distance(target) <= settings.threshold);
        }
    }

    #[test]
    fn full_steps_converge_in_few_iterations() {
        let chain = report_arm(true);
        let settings = SolverSettings {
            threshold: 1e-4,
            ..SolverSettings::for_method(Method::Dls)
        };
        let (run, _) = solve(&chain, &settings, Point::new(-1.0, 1.5));
        assert_eq!(run.status(), RunStatus::Reached);
        assert!(run.iterations() < 30, "{} iterations", run.iterations());
    }

    #[test]
    fn unreachable_target_ends_in_the_best_pose_straight_towards_it() {
        let target = Point::new(4.0, 4.0);
        for constrained in [false, true] {
            let chain = report_arm(constrained);
            for method in [Method::Dls, Method::LimitAware] {
                let (run, angles) = solve(&chain, &SolverSettings::for_method(method), target);
                assert!(matches!(run.status(), RunStatus::BestEffort(_)));
                assert_eq!(angles.as_slice(), run.best_angles());
                let best = chain.tip(&angles).distance(target);
                // Unconstrained, the optimum is the straight arm pointing at the target.
                // With limits the collar bone stops at 15°, and the rest points at the
                // target from the collar bone's end.
                let straight = if constrained {
                    let collar = chain.links[0];
                    let (s, c) = collar.limits.max.sin_cos();
                    let shoulder = chain.base + Point::new(s, c) * collar.length;
                    shoulder.distance(target) - (chain.reach() - collar.length)
                } else {
                    chain.base.distance(target) - chain.reach()
                };
                assert!(
                    best >= straight - 1e-9,
                    "better than the optimum? {best} < {straight}"
                );
                // Clamping loses the share of a joint held at its limit; solving without
                // it does not.
                let slack = if method == Method::LimitAware {
                    1e-3
                } else {
                    1e-2
                };
                assert!(
                    best - straight < slack,
                    "{method:?} {constrained}: best {best}, straight {straight}"
                );
            }
        }
    }

    #[test]
    fn limit_aware_escapes_where_clamping_sticks() {
        // Low in the right half: reachable only by bending the upper arm hard forward.
        let chain = report_arm(true);
        let target = Point::new(1.8, -0.6);
        let (clamped, _) = solve(&chain, &SolverSettings::for_method(Method::Dls), target);
        let (aware, angles) = solve(
            &chain,
            &SolverSettings::for_method(Method::LimitAware),
            target,
        );
        assert!(aware.best_distance() <= clamped.best_distance() + 1e-12);
        for (a, l) in angles.iter().zip(&chain.links) {
            assert!(l.limits.contains(*a));
        }
    }

    /// The report's arm at rest, with the scene's animated settings, starting a run to `target`.
    fn animated_run(target: Point) -> (Chain, SolverSettings, Vec<f64>, Run) {
        let chain = report_arm(true);
        let settings = SolverSettings {
            step_fraction: 0.01,
            stall_window: 200,
            ..SolverSettings::for_method(Method::LimitAware)
        };
        let angles = chain.rest_pose(true);
        let mut run = Run::default();
        run.start(&chain, &angles, target, &settings).unwrap();
        (chain, settings, angles, run)
    }

    /// Straight in front of the rest pose: the animated run bends the hand and finger back
    /// and crawls along their limits. Its stall check hands over to the full-step search
    /// after a few windows (with the 10⁻⁶ check of full steps it crawled for 1,738
    /// iterations, 3.4 s in the scene, before finding the way).
    #[test]
    fn an_animated_run_crawling_along_its_limits_hands_over_to_the_search() {
        let (chain, settings, mut angles, mut run) = animated_run(Point::new(0.631, 1.375));
        let mut shown = 0;
        while !run.iterate(&chain, &mut angles, &settings).is_finished() {
            shown += 1;
        }
        assert_eq!(run.status(), RunStatus::Reached);
        assert!(shown < 1_000, "{shown} iterations before reaching");
    }

    /// The search an animated run makes when it stalls is spread over its iterations, at
    /// most [`SEARCH_CHUNK`] of the search's a call, and the arm holds still meanwhile.
    #[test]
    fn an_animated_runs_search_is_spread_over_its_iterations() {
        let (chain, settings, mut angles, mut run) = animated_run(Point::new(-2.8, 3.8));
        let mut calls_searching = 0;
        loop {
            let (before, pose) = (run.iterations(), angles.clone());
            let was_searching = run.searching();
            let status = run.iterate(&chain, &mut angles, &settings);
            assert!(
                run.iterations() - before <= SEARCH_CHUNK,
                "one call did a whole search"
            );
            if was_searching && run.searching() {
                calls_searching += 1;
                assert_eq!(angles, pose, "the arm moved while searching");
            }
            if status.is_finished() {
                break;
            }
        }
        assert!(
            calls_searching > 1,
            "the search took {calls_searching} calls"
        );
        assert!(run.best_distance() <= chain.tip(&chain.rest_pose(true)).distance(run.target()));
    }

    #[test]
    fn report_method_with_zero_damping_stays_finite() {
        let chain = report_arm(true);
        let (run, angles) = solve(&chain, &SolverSettings::report(), Point::new(0.5, 3.9));
        assert_eq!(run.status(), RunStatus::BestEffort(EndReason::IterationCap));
        assert!(angles.iter().all(|a| a.is_finite()));
    }

    #[test]
    fn non_finite_target_is_rejected() {
        let chain = report_arm(true);
        let mut run = Run::default();
        let err = run
            .start(
                &chain,
                &[0.0; 5],
                Point::new(f64::NAN, 0.0),
                &SolverSettings::default(),
            )
            .unwrap_err();
        assert!(err.to_string().contains("not a finite point"));
        // Finite, but its distance would overflow to infinity.
        let far = Point::new(1e308, 1e308);
        assert!(
            run.start(&chain, &[0.0; 5], far, &SolverSettings::default())
                .is_err()
        );
        let edge = Point::new(MAX_COORDINATE, -MAX_COORDINATE);
        run.start(&chain, &[0.0; 5], edge, &SolverSettings::default())
            .unwrap();
        assert!(run.distance().is_finite());
    }

    #[test]
    fn method_names_round_trip() {
        for m in Method::ALL {
            assert_eq!(Method::from_name(m.name()), Some(m));
        }
        assert_eq!(Method::from_name("nope"), None);
    }
}
