//! A run's attempts: where one ends (stalled, or at its iteration cap), the next one, from
//! the start pose or a restart pose, or the run's end; and for a two-joint chain bent one
//! way, the chain narrowed to that side.

use super::{Error, FRUITLESS_ATTEMPTS, Run};
use crate::solver::angle::{heading, nearest_turn};
use crate::solver::chain::{Chain, Limits, Point};
use crate::solver::restart::restart_pose;
use crate::solver::settings::{Method, STALL_IMPROVEMENT, SolverSettings};
use crate::solver::status::{EndReason, RunStatus};

impl Run {
    /// For a two-joint chain the bend gives a sign: its own copy of the chain with the
    /// middle joint's range cut to that half (counter-clockwise: [0, π]; clockwise: [−π, 0]),
    /// where the range has any of it. Returns whether it made one.
    pub(super) fn narrow_to_side(&mut self, chain: &Chain) -> bool {
        if chain.len() != 2 || self.side == 0.0 {
            return false;
        }
        let limits = chain.links[1].limits;
        let (lo, hi) = if self.side > 0.0 {
            (0.0, std::f64::consts::PI)
        } else {
            (-std::f64::consts::PI, 0.0)
        };
        let (min, max) = (limits.min.max(lo), limits.max.min(hi));
        if min > max {
            return false;
        }
        // Boxed, so that the runs of other chains carry one pointer for it; made at the first
        // such start and reused after.
        let narrowed = match &mut self.narrowed {
            Some(narrowed) => {
                (**narrowed).clone_from(chain);
                narrowed
            }
            None => self.narrowed.insert(Box::new(chain.clone())),
        };
        narrowed.links[1].limits = Limits { min, max };
        true
    }

    /// This attempt has stalled or used its iterations. `LimitAware` then tries again, up to
    /// `restarts` times: first with plain clamping from the run's start pose (so that it is
    /// never worse than clamping alone), then from pseudo-random in-limit poses; the run
    /// ends when none is left, in the best pose of all attempts.
    pub(super) fn attempt_over(
        &mut self,
        chain: &Chain,
        angles: &mut [f64],
        settings: &SolverSettings,
        reason: EndReason,
    ) -> RunStatus {
        if !settings.method.restarts() || self.restarts >= settings.restarts {
            return self.end_or_defer(chain, angles, settings, reason);
        }
        // Beyond the ring the links can reach, the target is never reached: after the
        // clamped attempt and one from another pose, a further attempt is only worth it
        // while the last one still found a nearer pose.
        let improved = self.attempt_best < self.attempt_start_best * (1.0 - STALL_IMPROVEMENT);
        self.fruitless = if improved { 0 } else { self.fruitless + 1 };
        if self.out_of_reach > settings.threshold
            && self.restarts >= 2
            && self.fruitless >= FRUITLESS_ATTEMPTS
        {
            return self.end_or_defer(chain, angles, settings, reason);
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
        self.fresh_attempt(chain, angles, settings)
    }

    /// Whether `chain` has two joints and its middle angle has the other sign than the bend
    /// asks.
    pub(super) fn two_joints_bent_wrong(&self, chain: &Chain, angles: &[f64]) -> bool {
        chain.len() == 2 && self.side * angles[1] < 0.0
    }

    /// The run's end, unless it is aimed and short of the position: position first, it then
    /// tries once more from its start with the aim left out until the position is met (the
    /// turns can lead the joints onto limits the position needs). Not out of reach, where no
    /// pose meets the position.
    pub(super) fn end_or_defer(
        &mut self,
        chain: &Chain,
        angles: &mut [f64],
        settings: &SolverSettings,
        reason: EndReason,
    ) -> RunStatus {
        if self.aim.is_none()
            || self.aim_deferred
            || self.best.position <= settings.threshold
            || self.out_of_reach > settings.threshold
        {
            return self.end(angles, reason);
        }
        self.aim_deferred = true;
        angles.copy_from_slice(&self.start_angles);
        self.attempt_rule = settings.method;
        self.fresh_attempt(chain, angles, settings)
    }

    /// A new attempt from `angles`, as a fresh run would start (the best pose kept).
    pub(super) fn fresh_attempt(
        &mut self,
        chain: &Chain,
        angles: &mut [f64],
        settings: &SolverSettings,
    ) -> RunStatus {
        let error = self.error_of(chain.tip(angles), angles, settings);
        let score = error.score;
        self.error = error;
        self.accepted_error = Error::WORST;
        self.boost = 0.0;
        self.scratch.release_holds();
        self.attempt_best = score;
        self.window_best = score;
        self.window_iterations = 0;
        self.attempt_iterations = 0;
        if score < self.best.score {
            self.best = error;
            self.best_angles.copy_from_slice(angles);
        }
        self.attempt_start_best = self.best.score;
        if error.met {
            self.status = RunStatus::Reached;
        }
        self.status
    }
}

/// `angles` mirrored across the line from the chain's base to `target` (the first joint to
/// twice the line's heading less its own, every other angle negated), if that pose is
/// within the limits or they are off; else unchanged. Its middle joint then lies on the
/// other side of the line.
pub(super) fn mirror_across(chain: &Chain, target: Point, constraints: bool, angles: &mut [f64]) {
    let n = chain.len();
    if n == 0 || target == chain.base {
        return;
    }
    let line = heading(target - chain.base);
    let first = nearest_turn(2.0 * line - angles[0], angles[0]);
    let fits = |i: usize, a: f64| !constraints || chain.links[i].limits.contains(a);
    if !fits(0, first) || !(1..n).all(|i| fits(i, -angles[i])) {
        return;
    }
    angles[0] = first;
    for a in &mut angles[1..n] {
        *a = -*a;
    }
}
