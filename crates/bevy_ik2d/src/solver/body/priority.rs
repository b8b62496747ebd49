//! The priority stack of a body's step: each level's rows projected into the null space of
//! the levels above, limits kept level by level, the posture below every goal, and the
//! Cholesky solve of each level's small system.

// The matrix loops index several arrays by the same row and column: iterators over one of
// them would hide that.
#![allow(clippy::needless_range_loop)]

use super::model::{Body, BodyGoal, BodySettings, GoalTarget, JointKind};
use super::pose::{add_columns, residual, shortfall, world};
use super::run::BodyRun;

impl BodyRun {
    /// The rows of the goals `order[start..end]` at the frames evaluated, into `jq` and `e`
    /// (each scaled by the square root of its weight); returns how many.
    pub(super) fn rows(
        &mut self,
        body: &Body,
        goals: &[BodyGoal],
        start: usize,
        end: usize,
    ) -> usize {
        let n = body.joints.len();
        let mut m = 0;
        for k in start..end {
            let goal = &goals[self.order[k]];
            let (mut d, angle) = residual(&self.frames, goal);
            // The step is first-order: a far target is approached a bounded way at a time.
            let far = 0.25 * self.size;
            if d.length() > far {
                d = d * (far / d.length());
            }
            let w = goal.weight.sqrt();
            let effector = world(&self.frames, goal.joint, goal.point);
            let (x, rest) = self.jq[m * n..].split_at_mut(n);
            let y = &mut rest[..n];
            x.fill(0.0);
            y.fill(0.0);
            add_columns(
                body,
                &self.frames,
                goal.joint,
                effector,
                goal.joints,
                1.0,
                [x, y],
            );
            if let GoalTarget::On { joint, point } = goal.target {
                let target = world(&self.frames, joint, point);
                add_columns(body, &self.frames, joint, target, u32::MAX, -1.0, [x, y]);
            }
            x.iter_mut().chain(y.iter_mut()).for_each(|v| *v *= w);
            self.e[m] = w * d.x;
            self.e[m + 1] = w * d.y;
            m += 2;
            if goal.aim.is_some() {
                let row = &mut self.jq[m * n..(m + 1) * n];
                row.fill(0.0);
                for j in body.chain_of(goal.joint, goal.joints) {
                    if body.joints[j].kind == JointKind::Turn {
                        row[j] = w * self.size;
                    }
                }
                self.e[m] = w * self.size * angle.clamp(-0.5, 0.5);
                m += 1;
            }
        }
        m
    }

    /// Each joint's weight factor: the square root of its share, 1 / (1 + stiffness), in
    /// the units that make a slide's column a length as a turn's is.
    pub(super) fn weigh(&mut self, body: &Body) {
        for (j, joint) in body.joints.iter().enumerate() {
            let unit = match joint.kind {
                JointKind::Turn => 1.0,
                JointKind::Slide { .. } => self.size,
            };
            self.c[j] = (1.0 / (1.0 + joint.stiffness.max(0.0))).sqrt() * unit;
        }
    }

    /// The projector onto every weighted value: the null space of no goal.
    pub(super) fn reset_projector(&mut self, n: usize) {
        self.dz.fill(0.0);
        self.p.fill(0.0);
        for j in 0..n {
            self.p[j * n + j] = 1.0;
        }
        self.identity = true;
    }

    /// The step: each level's in turn, in the null space of those before it, and the
    /// posture's last; then the values moved by it.
    ///
    /// Limits are kept level by level (the saturation of Flacco, De Luca and Khatib 2012):
    /// where a level's step would carry a joint past a limit, the step goes as far as that
    /// limit allows, the joint is held there for this level and every lower one (its
    /// direction taken out of the projector), and the rest of the level's step is solved
    /// again without it. A lower level can thus never take a joint from a higher one, and
    /// a held joint lands on its limit exactly.
    pub(super) fn step(
        &mut self,
        body: &Body,
        goals: &[BodyGoal],
        values: &mut [f64],
        settings: &BodySettings,
    ) {
        let n = body.joints.len();
        self.weigh(body);
        self.reset_projector(n);
        // Whether the posture pulls any joint (a stiff one the goals use, or any): the
        // projector past the last level serves only its step.
        let pulls = settings.posture > 0.0
            && body.joints.iter().enumerate().any(|(j, joint)| {
                (self.used[j] || settings.posture_everywhere) && joint.stiffness > 0.0
            });
        for l in 0..self.levels.len() {
            let start = self.levels[l];
            let end = *self.levels.get(l + 1).unwrap_or(&self.order.len());
            let mut m = 0;
            let mut fresh = false;
            for _ in 0..=n {
                m = self.rows(body, goals, start, end);
                self.level_step(n, m, settings.max_step);
                if !self.saturate(body, values, settings) {
                    fresh = true;
                    break;
                }
            }
            if !fresh {
                // The last pass held a joint: the rows again, projected anew.
                m = self.rows(body, goals, start, end);
            }
            if pulls || l + 1 < self.levels.len() {
                self.narrow(n, m, fresh);
            }
            self.after[l * n..(l + 1) * n].copy_from_slice(&self.dz);
        }
        if pulls {
            // As a level's: as far as the limits allow, a joint that stops held, the rest
            // of the pull taken again without it.
            for _ in 0..=n {
                self.posture_step(body, values, settings);
                if !self.saturate(body, values, settings) {
                    break;
                }
            }
        }
        self.guard(body, goals, values);
        let mut motion: f64 = 0.0;
        for j in 0..n {
            let before = values[j];
            let next = values[j] + self.c[j] * self.dz[j];
            values[j] = if settings.constraints {
                body.joints[j].limits.clamp(next)
            } else {
                next
            };
            motion = motion.max((values[j] - before).abs() * self.unit[j]);
        }
        self.motion = motion;
    }

    /// Keeps the lower levels' steps from undoing the higher ones' beyond first order: where
    /// the whole step leaves a level further from its goals (beyond their thresholds) than
    /// the step up to that level alone does, what the levels below it add is halved, up
    /// to four times, then dropped.
    pub(super) fn guard(&mut self, body: &Body, goals: &[BodyGoal], values: &[f64]) {
        let n = body.joints.len();
        for l in 0..self.levels.len().saturating_sub(1) {
            // What the levels below add moves level l's effectors by its square (times the
            // body's size) at most: below a thousandth of a radian, a millionth of the size.
            let below = (0..n)
                .map(|j| (self.c[j] * (self.dz[j] - self.after[l * n + j])).abs() * self.unit[j])
                .fold(0.0, f64::max);
            if below < 1e-3 {
                continue;
            }
            let own = self.level_shortfall(body, goals, values, l, Some(l));
            let mut tries = 0;
            while self.level_shortfall(body, goals, values, l, None) > own * (1.0 + 1e-9) + 1e-15 {
                tries += 1;
                let keep = if tries > 4 { 0.0 } else { 0.5 };
                for j in 0..n {
                    let base = self.after[l * n + j];
                    self.dz[j] = base + keep * (self.dz[j] - base);
                }
                if tries > 4 {
                    break;
                }
            }
        }
    }

    /// Level `l`'s score at `values` moved by the step as level `upto` left it (`None`:
    /// the whole step).
    pub(super) fn level_shortfall(
        &mut self,
        body: &Body,
        goals: &[BodyGoal],
        values: &[f64],
        l: usize,
        upto: Option<usize>,
    ) -> f64 {
        let n = body.joints.len();
        for j in 0..n {
            let dz = upto.map_or(self.dz[j], |u| self.after[u * n + j]);
            self.trial[j] = values[j] + self.c[j] * dz;
        }
        body.frames(&self.trial, &mut self.trial_frames);
        let end = *self.levels.get(l + 1).unwrap_or(&self.order.len());
        self.order[self.levels[l]..end]
            .iter()
            .map(|&g| shortfall(&self.trial_frames, &goals[g], self.size))
            .sum()
    }

    /// The posture's step, in the null space of every goal: each joint pulled towards its
    /// preferred value by its stiffness' share, into `level`.
    pub(super) fn posture_step(&mut self, body: &Body, values: &[f64], settings: &BodySettings) {
        let n = body.joints.len();
        self.b.fill(0.0);
        for (j, joint) in body.joints.iter().enumerate() {
            if !(self.used[j] || settings.posture_everywhere) {
                continue;
            }
            let stiffness = joint.stiffness.max(0.0);
            // From where the step so far leaves the joint.
            let at = values[j] + self.c[j] * self.dz[j];
            let pull = settings.posture * (joint.preferred - at) * stiffness / (1.0 + stiffness);
            self.b[j] = pull / self.c[j];
        }
        for i in 0..n {
            let mut s = 0.0;
            for j in 0..n {
                s += self.p[i * n + j] * self.b[j];
            }
            self.level[i] = s;
        }
    }

    /// Adds as much of `level` to `dz` as the limits allow; where a joint stops it, holds
    /// that joint (its direction out of the projector) and returns true, the rest of the
    /// step to be solved again.
    pub(super) fn saturate(
        &mut self,
        body: &Body,
        values: &[f64],
        settings: &BodySettings,
    ) -> bool {
        let n = body.joints.len();
        let mut share = 1.0;
        let mut stop = None;
        if settings.constraints {
            for j in 0..n {
                let move_j = self.c[j] * self.level[j];
                if move_j == 0.0 || self.p[j * n + j] <= 1e-12 {
                    continue;
                }
                let limits = body.joints[j].limits;
                let at = values[j] + self.c[j] * self.dz[j];
                let room = if move_j > 0.0 {
                    limits.max - at
                } else {
                    limits.min - at
                };
                let allowed = (room / move_j).max(0.0);
                if allowed < share {
                    share = allowed;
                    stop = Some(j);
                }
            }
        }
        for j in 0..n {
            self.dz[j] += share * self.level[j];
        }
        let Some(j) = stop else {
            return false;
        };
        // P ← P − P eⱼ eⱼᵀ P / Pⱼⱼ: the joint held for this level and below.
        let pjj = self.p[j * n + j];
        for k in 0..n {
            self.b[k] = self.p[k * n + j];
        }
        for r in 0..n {
            let br = self.b[r] / pjj;
            if br == 0.0 {
                continue;
            }
            for k in 0..n {
                self.p[r * n + k] -= br * self.b[k];
            }
        }
        self.identity = false;
        true
    }

    /// One level's step (its rows in `jq` and `e`), in the null space of the levels before
    /// it, into `level`: A = J C P, Δz = Aᵀ (A Aᵀ + λ²)⁻¹ (e − J C dz), bounded to
    /// `max_step`. Leaves A in `a` and A Aᵀ in `g`.
    pub(super) fn level_step(&mut self, n: usize, m: usize, max_step: f64) {
        self.level.fill(0.0);
        if m == 0 {
            return;
        }
        self.project_rows(n, m);
        let largest = (0..m).map(|i| self.g[i * m + i]).fold(0.0, f64::max);
        let e2: f64 = self.e[..m].iter().map(|e| e * e).sum();
        // Damping that fades as the level closes on its goals (Levenberg–Marquardt).
        let lambda2 = 0.05 * e2 + 1e-12 * self.size * self.size + 1e-14 * largest;
        self.v[..m * m].copy_from_slice(&self.g[..m * m]);
        cholesky(&mut self.v[..m * m], m, lambda2);
        self.y[..m].copy_from_slice(&self.e[..m]);
        cholesky_solve(&self.v[..m * m], m, &mut self.y[..m]);
        let mut most: f64 = 0.0;
        for j in 0..n {
            let mut step = 0.0;
            for r in 0..m {
                step += self.a[r * n + j] * self.y[r];
            }
            self.level[j] = step;
            most = most.max((self.c[j] * step).abs() * self.unit[j]);
        }
        // Each level's step bounded on its own, so that a lower level's large one (in the
        // null space above) never slows the levels above it.
        if most > max_step {
            let scale = max_step / most;
            self.level.iter_mut().for_each(|v| *v *= scale);
        }
    }

    /// The rows less what `dz` already moves them (e ← e − J C dz), projected
    /// (A = J C P, or J C while P is the identity), and G = A Aᵀ.
    pub(super) fn project_rows(&mut self, n: usize, m: usize) {
        for r in 0..m {
            let row = &self.jq[r * n..(r + 1) * n];
            // The joints the row moves: the terms of the others add nothing.
            let (lo, hi) = span(row);
            let mut moved = 0.0;
            for j in lo..hi {
                moved += row[j] * self.c[j] * self.dz[j];
            }
            self.e[r] -= moved;
            if self.identity {
                for j in 0..n {
                    self.a[r * n + j] = row[j] * self.c[j];
                }
            } else {
                for j in 0..n {
                    let mut s = 0.0;
                    for k in lo..hi {
                        s += row[k] * self.c[k] * self.p[k * n + j];
                    }
                    self.a[r * n + j] = s;
                }
            }
        }
        for r in 0..m {
            self.span_a[r] = span(&self.a[r * n..(r + 1) * n]);
        }
        // Each sum over the columns where both rows are not zero: the terms outside add
        // nothing, and rows of chains that share no joint give 0.
        for r in 0..m {
            let (lo_r, hi_r) = self.span_a[r];
            for s in 0..=r {
                let (lo_s, hi_s) = self.span_a[s];
                let mut sum = 0.0;
                for j in lo_r.max(lo_s)..hi_r.min(hi_s) {
                    sum += self.a[r * n + j] * self.a[s * n + j];
                }
                self.g[r * m + s] = sum;
                self.g[s * m + r] = sum;
            }
        }
    }

    /// Narrows the projector by a level's rows once its step is taken (`fresh`: A and G
    /// still stand from the level's last step): P ← P − Aᵀ (A Aᵀ)⁺ A, so that a lower
    /// level moves this one's effectors not at all to first order. The pseudo-inverse is
    /// the Cholesky inverse of G with a shift of 1e-10 of its largest entry, which drops
    /// the directions a singular pose has lost.
    pub(super) fn narrow(&mut self, n: usize, m: usize, fresh: bool) {
        if m == 0 {
            return;
        }
        if !fresh {
            self.project_rows(n, m);
        }
        let largest = (0..m).map(|i| self.g[i * m + i]).fold(0.0, f64::max);
        self.v[..m * m].copy_from_slice(&self.g[..m * m]);
        cholesky(&mut self.v[..m * m], m, largest * 1e-10 + 1e-300);
        // W = G⁻¹ A, column by column, into `jq` (the rows are spent).
        for j in 0..n {
            for r in 0..m {
                self.y[r] = self.a[r * n + j];
            }
            cholesky_solve(&self.v[..m * m], m, &mut self.y[..m]);
            for r in 0..m {
                self.jq[r * n + j] = self.y[r];
            }
        }
        for r in 0..m {
            self.span_w[r] = span(&self.jq[r * n..(r + 1) * n]);
        }
        // P ← P − Aᵀ W: each entry of Aᵀ W summed in the rows' order, over the columns of
        // each row's spans alone (the other terms add nothing).
        let taken = &mut self.taken[..n * n];
        taken.fill(0.0);
        for r in 0..m {
            let ((lo_a, hi_a), (lo_w, hi_w)) = (self.span_a[r], self.span_w[r]);
            for j in lo_a..hi_a {
                let x = self.a[r * n + j];
                for k in j.max(lo_w)..hi_w {
                    taken[j * n + k] += x * self.jq[r * n + k];
                }
            }
        }
        for j in 0..n {
            for k in j..n {
                let s = taken[j * n + k];
                self.p[j * n + k] -= s;
                if k != j {
                    self.p[k * n + j] -= s;
                }
            }
        }
        self.identity = false;
    }

    /// For each goal left short, the goal of a higher level that held it: its first-order
    /// way to its target is closed in the null space of the levels above, and opens when
    /// that goal alone is left out. (Run at a run's end: it allocates.)
    pub(super) fn blame(&mut self, body: &Body, goals: &[BodyGoal]) {
        let order = self.order.clone();
        for l in 1..self.levels.len() {
            let above = &order[..self.levels[l]];
            let end = *self.levels.get(l + 1).unwrap_or(&order.len());
            for &g in &order[self.levels[l]..end] {
                if self.outcomes[g].met {
                    continue;
                }
                // Openings in units of the goal's miss times the body's size: about 1 where
                // the goal's own joints can move its effector along the miss, about 0 where
                // nothing can.
                let scale = self.outcomes[g].distance.max(1e-12) * self.size;
                let free = self.opening(body, goals, g, &[]) / scale;
                let now = self.opening(body, goals, g, above) / scale;
                if free < 0.05 || now > 0.05 || now > 0.5 * free {
                    continue;
                }
                let held_by = above.iter().copied().find(|&h| {
                    let others: Vec<usize> = above.iter().copied().filter(|&o| o != h).collect();
                    self.opening(body, goals, g, &others) / scale > 0.5 * free
                });
                self.outcomes[g].held_by = held_by.or_else(|| above.first().copied());
            }
        }
        self.order = order;
    }

    /// How far goal `g`'s first-order way to its target (|P Cᵀ Jᵀ e|) is open in the null
    /// space of the goals `above`, each its own level (limits aside).
    pub(super) fn opening(
        &mut self,
        body: &Body,
        goals: &[BodyGoal],
        g: usize,
        above: &[usize],
    ) -> f64 {
        let n = body.joints.len();
        self.weigh(body);
        self.reset_projector(n);
        for &h in above {
            self.order.clear();
            self.order.push(h);
            let m = self.rows(body, goals, 0, 1);
            self.narrow(n, m, false);
        }
        self.order.clear();
        self.order.push(g);
        let m = self.rows(body, goals, 0, 1);
        let mut total = 0.0;
        for j in 0..n {
            let mut s = 0.0;
            for r in 0..m {
                let mut a = 0.0;
                for k in 0..n {
                    a += self.jq[r * n + k] * self.c[k] * self.p[k * n + j];
                }
                s += a * self.e[r];
            }
            total += s * s;
        }
        total.sqrt()
    }
}

/// The span `lo..hi` of `row`'s entries that are not zero (`0..0` for none).
fn span(row: &[f64]) -> (usize, usize) {
    match row.iter().position(|&v| v != 0.0) {
        Some(lo) => (
            lo,
            row.iter().rposition(|&v| v != 0.0).map_or(lo, |hi| hi + 1),
        ),
        None => (0, 0),
    }
}

/// The Cholesky factor L of the symmetric `m`×`m` `g` + `shift` I, in place (lower
/// triangle, row-major). A pivot that is not positive (a direction the rows do not span)
/// leaves its column 0, so that [`cholesky_solve`] gives 0 along it.
pub(super) fn cholesky(g: &mut [f64], m: usize, shift: f64) {
    for i in 0..m {
        g[i * m + i] += shift;
    }
    for j in 0..m {
        let mut d = g[j * m + j];
        for k in 0..j {
            d -= g[j * m + k] * g[j * m + k];
        }
        let pivot = if d > shift * 1e-3 { d.sqrt() } else { 0.0 };
        g[j * m + j] = pivot;
        for i in (j + 1)..m {
            let mut s = g[i * m + j];
            for k in 0..j {
                s -= g[i * m + k] * g[j * m + k];
            }
            g[i * m + j] = if pivot > 0.0 { s / pivot } else { 0.0 };
        }
    }
}

/// Solves L Lᵀ x = b in place with the factor [`cholesky`] left (0 along a dropped pivot).
/// Each sum runs only over the span of `b` that is not zero yet (a term of a zero entry
/// takes nothing off): a body's legs that share no joint give block-diagonal factors and
/// sparse columns, whose solves this keeps to their own block.
pub(super) fn cholesky_solve(l: &[f64], m: usize, b: &mut [f64]) {
    // The span [lo, hi) of b's entries so far that are not zero.
    let (mut lo, mut hi) = (m, 0);
    for i in 0..m {
        let mut s = b[i];
        for k in lo..hi.min(i) {
            s -= l[i * m + k] * b[k];
        }
        b[i] = if l[i * m + i] > 0.0 {
            s / l[i * m + i]
        } else {
            0.0
        };
        if b[i] != 0.0 {
            lo = lo.min(i);
            hi = i + 1;
        }
    }
    // Back from the last entry that is not zero (past it every entry stays zero), each sum
    // over the entries above `i` from the lowest that is not zero.
    let top = hi;
    for i in (0..top).rev() {
        let mut s = b[i];
        for k in lo.max(i + 1)..top {
            s -= l[k * m + i] * b[k];
        }
        b[i] = if l[i * m + i] > 0.0 {
            s / l[i * m + i]
        } else {
            0.0
        };
        if b[i] != 0.0 {
            lo = i;
        }
    }
}
