//! A body's run: its buffers, its lifecycle (start, iterate, finish, restart) and its best
//! pose, level by level.

// The matrix loops index several arrays by the same row and column: iterators over one of
// them would hide that.
#![allow(clippy::needless_range_loop)]

use super::super::restart::{SplitMix64, draw_range};
use super::super::run::POSTURE_SETTLED;
use super::super::status::{EndReason, RunStatus};
use super::model::{Body, BodyError, BodyGoal, BodySettings, GoalOutcome, GoalTarget, JointKind};
use super::pose::{Frame, residual, shortfall};

/// Up to three rows of one goal: x, y, and the aim.
pub(super) const ROWS: usize = 3;

/// A body's run: the buffers its iterations use (sized at the start: no iteration
/// allocates), its best pose and how each goal stands.
#[derive(Clone, Debug, Default)]
pub struct BodyRun {
    pub(super) frames: Vec<Frame>,
    /// The goals' indices, level by level; and where each level starts in it.
    pub(super) order: Vec<usize>,
    pub(super) levels: Vec<usize>,
    /// This level's Jacobian over the joints' values (rows × n), and its errors.
    pub(super) jq: Vec<f64>,
    pub(super) e: Vec<f64>,
    /// The same rows projected into the null space of the levels above (rows × n).
    pub(super) a: Vec<f64>,
    /// Each row of `a`, and of `jq` once narrowing has put G⁻¹ A there: the span of its
    /// entries that are not zero, `lo..hi` (a chain moves only its own joints).
    pub(super) span_a: Vec<(usize, usize)>,
    pub(super) span_w: Vec<(usize, usize)>,
    /// What narrowing takes off the projector, Aᵀ W (n × n, its upper triangle).
    pub(super) taken: Vec<f64>,
    /// A Aᵀ and its eigenvectors (rows × rows).
    pub(super) g: Vec<f64>,
    pub(super) v: Vec<f64>,
    /// The null-space projector of the levels so far (n × n), in the weighted values, and
    /// whether it is still the identity.
    pub(super) p: Vec<f64>,
    pub(super) identity: bool,
    /// The step in the weighted values, and in the values.
    pub(super) dz: Vec<f64>,
    pub(super) dq: Vec<f64>,
    /// Each joint's weight factor.
    pub(super) c: Vec<f64>,
    /// A level's multipliers, the inverse eigenvalues of its projector, and one row of it.
    pub(super) y: Vec<f64>,
    /// A level's step, before it is bounded; and what one unit of each weighted value
    /// counts as change (1 for a turn, the axis' share of the body's size for a slide).
    pub(super) level: Vec<f64>,
    pub(super) unit: Vec<f64>,
    /// `dz` as each level left it, level by level; a trial pose and its frames.
    pub(super) after: Vec<f64>,
    pub(super) trial: Vec<f64>,
    pub(super) trial_frames: Vec<Frame>,
    pub(super) inverse: Vec<f64>,
    pub(super) b: Vec<f64>,
    pub(super) best: Vec<f64>,
    pub(super) best_score: Vec<f64>,
    pub(super) score: Vec<f64>,
    /// The scores at the last progress (see `since_best`).
    pub(super) mark: Vec<f64>,
    /// Whether each joint keeps its value at a restart.
    pub(super) keep: Vec<bool>,
    /// Whether some goal turns each joint: the posture moves no other.
    pub(super) used: Vec<bool>,
    pub(super) outcomes: Vec<GoalOutcome>,
    pub(super) size: f64,
    pub(super) iterations: u32,
    pub(super) since_best: u32,
    /// Iterations since the best pose first met every goal.
    pub(super) met_for: u32,
    pub(super) restarts: u32,
    /// The largest change of the last step (radians, or the body's size for a slide).
    pub(super) motion: f64,
    pub(super) status: Option<RunStatus>,
}

/// Whether the scores `now` beat `than`, level by level: the first level that differs by
/// more than `margin` of itself decides.
pub(super) fn beats(now: &[f64], than: &[f64], margin: f64) -> bool {
    for (&now, &than) in now.iter().zip(than) {
        if than.is_infinite() {
            return true;
        }
        let by = margin * than + 1e-18;
        if now < than - by {
            return true;
        }
        if now > than + by {
            return false;
        }
    }
    false
}

impl BodyRun {
    /// Starts a run from `values` towards `goals`. Buffers are sized here.
    pub fn start(
        &mut self,
        body: &Body,
        goals: &[BodyGoal],
        values: &[f64],
    ) -> Result<(), BodyError> {
        body.check(goals, values)?;
        self.order_levels(goals);
        self.size_buffers(body, goals);
        self.best.clear();
        self.best.extend_from_slice(values);
        self.size = body.size();
        self.iterations = 0;
        self.since_best = 0;
        self.met_for = 0;
        self.restarts = 0;
        self.motion = f64::INFINITY;
        self.status = Some(RunStatus::Moving);
        Ok(())
    }

    /// The goals' order by level (stable: the goals of one level keep their given order),
    /// and where each level starts in it.
    fn order_levels(&mut self, goals: &[BodyGoal]) {
        self.order.clear();
        self.order.extend(0..goals.len());
        // Stable: the goals of one level keep their given order.
        self.order.sort_by_key(|&g| goals[g].level);
        self.levels.clear();
        for (k, &g) in self.order.iter().enumerate() {
            if k == 0 || goals[self.order[k - 1]].level != goals[g].level {
                self.levels.push(k);
            }
        }
    }

    /// Every buffer sized for `body` and `goals` (their levels ordered), so that no
    /// iteration allocates; each joint's unit, and which joints a goal uses.
    fn size_buffers(&mut self, body: &Body, goals: &[BodyGoal]) {
        let n = body.joints.len();
        self.frames.clear();
        self.frames.resize(n, Frame::default());
        let most = self
            .levels
            .iter()
            .enumerate()
            .map(|(l, &s)| self.levels.get(l + 1).unwrap_or(&goals.len()) - s)
            .max()
            .unwrap_or(0)
            * ROWS;
        let sized = |v: &mut Vec<f64>, len: usize| {
            v.clear();
            v.resize(len, 0.0);
        };
        sized(&mut self.jq, most * n);
        sized(&mut self.a, most * n);
        self.span_a.clear();
        self.span_a.resize(most, (0, 0));
        self.span_w.clear();
        self.span_w.resize(most, (0, 0));
        sized(&mut self.e, most);
        sized(&mut self.g, most * most);
        sized(&mut self.v, most * most);
        sized(&mut self.p, n * n);
        sized(&mut self.taken, n * n);
        sized(&mut self.dz, n);
        sized(&mut self.dq, n);
        sized(&mut self.c, n);
        sized(&mut self.y, most);
        sized(&mut self.inverse, most);
        sized(&mut self.b, n);
        sized(&mut self.level, n);
        sized(&mut self.after, n * self.levels.len());
        sized(&mut self.trial, n);
        self.trial_frames.clear();
        self.trial_frames.resize(n, Frame::default());
        self.unit.clear();
        let size = body.size();
        self.unit
            .extend(body.joints.iter().map(|joint| match joint.kind {
                JointKind::Turn => 1.0,
                JointKind::Slide { axis } => axis.length() / size,
            }));
        // One score a level, and the posture's last.
        self.best_score.clear();
        self.best_score.resize(self.levels.len() + 1, f64::INFINITY);
        self.score.clear();
        self.score.resize(self.levels.len() + 1, 0.0);
        self.mark.clear();
        self.mark.resize(self.levels.len() + 1, f64::INFINITY);
        self.keep.clear();
        self.keep.resize(n, false);
        self.used.clear();
        self.used.resize(n, false);
        for goal in goals {
            for j in body.chain_of(goal.joint, goal.joints) {
                self.used[j] = true;
            }
        }
        // Without goals, the posture has the whole body.
        if goals.is_empty() {
            self.used.fill(true);
        }
        self.outcomes.clear();
        self.outcomes.resize(goals.len(), GoalOutcome::default());
    }

    /// One iteration: the pose evaluated, the run ended if it should (at its best pose),
    /// else `values` updated by one step.
    pub fn iterate(
        &mut self,
        body: &Body,
        goals: &[BodyGoal],
        values: &mut [f64],
        settings: &BodySettings,
    ) -> RunStatus {
        let Some(status) = self.status else {
            return RunStatus::BestEffort(EndReason::Stalled);
        };
        if status.is_finished() {
            return status;
        }
        if !self.evaluate(body, goals, values, settings) && self.unbend(body, goals, values) {
            self.evaluate(body, goals, values, settings);
        }
        // Progress is a pose nearer its goals by a hundredth than the one the count started
        // from (the posture counted only once every goal is met): a run creeping along a
        // limit, or only settling its posture while a goal is stuck, stalls as one that
        // stands still does.
        let counted = self.levels.len() + usize::from(self.best_met());
        if beats(&self.score[..counted], &self.mark[..counted], 1e-2) {
            self.mark.copy_from_slice(&self.score);
            self.since_best = 0;
        } else {
            self.since_best += 1;
        }
        if beats(&self.score, &self.best_score, 1e-6) {
            self.best.copy_from_slice(values);
            std::mem::swap(&mut self.best_score, &mut self.score);
        }
        let stalled = self.since_best >= settings.stall_iterations.max(1);
        let restart = stalled && !self.best_met() && self.restarts < settings.restarts;
        if restart {
            self.restart(body, goals, values, settings);
        }
        if self.best_met() {
            self.met_for += 1;
        }
        let settled = settings.posture <= 0.0
            || self.motion <= POSTURE_SETTLED
            || self.met_for > settings.settle_iterations
            || stalled;
        let capped = self.iterations >= settings.max_iterations;
        let end = if self.best_met() && (settled || capped) {
            Some(RunStatus::Reached)
        } else if stalled && !restart {
            Some(RunStatus::BestEffort(EndReason::Stalled))
        } else if capped {
            Some(RunStatus::BestEffort(EndReason::IterationCap))
        } else {
            None
        };
        if let Some(end) = end {
            values.copy_from_slice(&self.best);
            self.evaluate(body, goals, values, settings);
            self.blame(body, goals);
            self.status = Some(end);
            return end;
        }
        self.step(body, goals, values, settings);
        self.iterations += 1;
        RunStatus::Moving
    }

    /// Runs at most `budget` iterations; returns how many were done.
    pub fn advance(
        &mut self,
        body: &Body,
        goals: &[BodyGoal],
        values: &mut [f64],
        settings: &BodySettings,
        budget: u32,
    ) -> u32 {
        let before = self.iterations;
        for _ in 0..budget {
            if self.iterate(body, goals, values, settings).is_finished() {
                break;
            }
        }
        self.iterations - before
    }

    /// Runs to the end.
    pub fn finish(
        &mut self,
        body: &Body,
        goals: &[BodyGoal],
        values: &mut [f64],
        settings: &BodySettings,
    ) -> RunStatus {
        loop {
            let status = self.iterate(body, goals, values, settings);
            if status.is_finished() {
                return status;
            }
        }
    }

    /// Where the run stands (`None` before a start).
    pub fn status(&self) -> Option<RunStatus> {
        self.status
    }

    /// Iterations done so far (over every restart).
    pub fn iterations(&self) -> u32 {
        self.iterations
    }

    /// How many times the run restarted from another pose.
    pub fn restarts(&self) -> u32 {
        self.restarts
    }

    /// How each goal stands at the last evaluation, in the order given.
    pub fn outcomes(&self) -> &[GoalOutcome] {
        &self.outcomes
    }

    /// The values of the best pose seen.
    pub fn best(&self) -> &[f64] {
        &self.best
    }

    /// Whether the best pose meets every goal (its scores are all 0 but the posture's).
    pub(super) fn best_met(&self) -> bool {
        self.best_score[..self.levels.len()]
            .iter()
            .all(|&s| s == 0.0)
    }

    /// Starts again from another pose within the limits, drawn from the targets and the
    /// restart's number (a slide without limits keeps its value, as does a joint no goal
    /// turns). Odd restarts start from
    /// the best pose and draw only the joints no goal it meets turns for (the hands tried
    /// again with the feet kept where they stand); even ones draw every joint.
    pub(super) fn restart(
        &mut self,
        body: &Body,
        goals: &[BodyGoal],
        values: &mut [f64],
        settings: &BodySettings,
    ) {
        self.restarts += 1;
        let mut seed = u64::from(self.restarts) << 48;
        for goal in goals {
            let p = match goal.target {
                GoalTarget::Fixed(p) | GoalTarget::On { point: p, .. } => p,
            };
            seed = seed.rotate_left(7) ^ p.x.to_bits() ^ p.y.to_bits().rotate_left(29);
        }
        self.keep.fill(false);
        if self.restarts % 2 == 1 {
            values.copy_from_slice(&self.best);
            self.evaluate(body, goals, values, settings);
            for (goal, outcome) in goals.iter().zip(&self.outcomes) {
                if !outcome.met {
                    continue;
                }
                for j in body.chain_of(goal.joint, goal.joints) {
                    self.keep[j] = true;
                }
            }
        }
        let mut rng = SplitMix64::new(seed);
        for (((value, joint), &keep), &used) in values
            .iter_mut()
            .zip(&body.joints)
            .zip(&self.keep)
            .zip(&self.used)
        {
            let unit = rng.next_f64();
            let bounded = joint.limits.min.is_finite() && joint.limits.max.is_finite();
            // A joint no goal turns stays where it is, as the steps leave it.
            if used && !keep && (matches!(joint.kind, JointKind::Turn) || bounded) {
                let (lo, hi) = draw_range(joint.limits);
                *value = joint.limits.clamp(lo + (hi - lo) * unit);
            }
        }
        self.mark.fill(f64::INFINITY);
        self.since_best = 0;
    }

    /// Each goal's distance and angle error at `values` into `outcomes`, and each level's
    /// score (what is left of its goals beyond their thresholds) into `score`, the
    /// posture's (each joint's stiffness times its square distance from its preferred
    /// value) last; whether every goal is met.
    pub(super) fn evaluate(
        &mut self,
        body: &Body,
        goals: &[BodyGoal],
        values: &[f64],
        settings: &BodySettings,
    ) -> bool {
        body.frames(values, &mut self.frames);
        let mut all = true;
        self.score.iter_mut().for_each(|s| *s = 0.0);
        if settings.posture > 0.0 {
            let posture = self.score.last_mut().expect("a posture score");
            for (joint, &v) in body.joints.iter().zip(values) {
                let off = match joint.kind {
                    JointKind::Turn => v - joint.preferred,
                    JointKind::Slide { .. } => (v - joint.preferred) / self.size,
                };
                *posture += joint.stiffness.max(0.0) * off * off;
            }
        }
        for (l, &start) in self.levels.iter().enumerate() {
            let end = *self.levels.get(l + 1).unwrap_or(&self.order.len());
            for &g in &self.order[start..end] {
                let goal = &goals[g];
                let (d, angle) = residual(&self.frames, goal);
                let met = d.length() <= goal.threshold && angle.abs() <= goal.aim_threshold;
                all &= met;
                self.score[l] += shortfall(&self.frames, goal, self.size);
                self.outcomes[g] = GoalOutcome {
                    distance: d.length(),
                    angle_error: angle.abs(),
                    met,
                    held_by: None,
                };
            }
        }
        all
    }
}
