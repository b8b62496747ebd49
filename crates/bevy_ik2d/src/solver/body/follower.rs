//! How a body's shown pose follows its run's best, within its joints' speeds.

use super::super::chain::Limits;
use super::model::{Body, BodyGoal, BodyJoint, BodySettings};
use super::run::BodyRun;

/// A body's shown pose brought towards its goals and the best pose its run has found no
/// faster than its joints may move. Where every joint can get to the best pose this frame it
/// is there. Else a few iterations from the pose shown, each joint boxed within what its speed
/// allows this frame (and its limits), go for every goal by its priority, the posture pulling
/// towards the best pose; where those make no headway (a limb that must swing round to the
/// best pose's side), the pose moves along the straight line to the best one, and a few boxed
/// iterations put back every goal met at both ends of the way. A planted foot stays planted
/// while a hand is held back by its speed.
#[derive(Clone, Debug, Default)]
pub struct BodyFollower {
    boxed: Body,
    run: BodyRun,
    kept: Vec<BodyGoal>,
    /// Whether each goal is met at the best pose.
    at_best: Vec<bool>,
}

impl BodyFollower {
    /// Moves `shown` towards `best`, joint `j` by at most `moves[j]`. Returns whether a speed
    /// held a joint back (`shown` is then short of `best`).
    pub fn follow(
        &mut self,
        body: &Body,
        goals: &[BodyGoal],
        shown: &mut [f64],
        best: &[f64],
        moves: &[f64],
    ) -> bool {
        let n = body.joints.len();
        if shown.len() != n || best.len() != n || moves.len() != n {
            return false;
        }
        if (0..n).all(|j| (best[j] - shown[j]).abs() <= moves[j].max(0.0)) {
            shown.copy_from_slice(best);
            return false;
        }
        if self.run.start(body, goals, shown).is_err() {
            return true;
        }
        let plain = BodySettings::default();
        self.run.evaluate(body, goals, best, &plain);
        self.at_best.clear();
        self.at_best.extend(self.run.outcomes.iter().map(|o| o.met));
        self.run.evaluate(body, goals, shown, &plain);
        // Kept on the way: the goals met at both ends, above every goal that is not (a goal
        // still to be met moves, and no lower goal may hold it back).
        let moving = goals
            .iter()
            .zip(&self.run.outcomes)
            .zip(&self.at_best)
            .filter(|((_, o), there)| !(o.met && **there))
            .map(|((g, _), _)| g.level)
            .min();
        self.kept.clear();
        self.kept.extend(
            goals
                .iter()
                .zip(&self.run.outcomes)
                .zip(&self.at_best)
                .filter(|((g, o), there)| {
                    o.met && **there && moving.is_none_or(|level| g.level < level)
                })
                .map(|((g, _), _)| *g),
        );
        // In the null space of the kept goals, pulled towards the best pose, each joint
        // boxed within its speed.
        self.box_around(body, moves, best, shown);
        let settings = BodySettings {
            max_iterations: 12,
            restarts: 0,
            stall_iterations: 4,
            settle_iterations: 12,
            posture: 1.0,
            posture_everywhere: true,
            ..BodySettings::default()
        };
        if self.run.start(&self.boxed, &self.kept, shown).is_ok() {
            self.run.finish(&self.boxed, &self.kept, shown, &settings);
        }
        true
    }

    /// The body with each joint boxed within `moves` of `from` (and its limits), preferring
    /// `best` (every joint pulled, a stiff one as much as the rest).
    fn box_around(&mut self, body: &Body, moves: &[f64], best: &[f64], from: &[f64]) {
        self.boxed.joints.clear();
        self.boxed
            .joints
            .extend(body.joints.iter().enumerate().map(|(j, joint)| {
                let step = moves[j].max(0.0);
                BodyJoint {
                    limits: Limits {
                        min: joint.limits.min.max(from[j] - step).min(from[j]),
                        max: joint.limits.max.min(from[j] + step).max(from[j]),
                    },
                    preferred: best[j],
                    stiffness: joint.stiffness.max(0.0) + 1.0,
                    ..*joint
                }
            }));
    }
}
