//! The one interface a caller drives a run by.

use super::chain::{Chain, Point};
use super::goals::{Aim, Bend, Posture};
use super::settings::SolverSettings;
use super::status::{BadTarget, RunStatus};

/// What a caller drives a run by: [`Run`](super::Run), the solver's, and [`ChainRun`](super::ChainRun),
/// the same run paced for a game. The scene, the command line, the benchmark and the tests
/// take either through this.
pub trait Solve {
    /// Starts a run from `angles` towards `target`. Buffers are sized here, so that no
    /// iteration allocates.
    fn start(
        &mut self,
        chain: &Chain,
        angles: &[f64],
        target: Point,
        settings: &SolverSettings,
    ) -> Result<RunStatus, BadTarget>;

    /// One iteration: evaluate the pose, end (or restart) the run if it should, else update
    /// `angles`.
    fn iterate(
        &mut self,
        chain: &Chain,
        angles: &mut [f64],
        settings: &SolverSettings,
    ) -> RunStatus;

    /// Runs at most `budget` iterations; returns how many were done.
    fn advance(
        &mut self,
        chain: &Chain,
        angles: &mut [f64],
        settings: &SolverSettings,
        budget: u32,
    ) -> u32 {
        let before = self.iterations();
        for _ in 0..budget {
            if self.iterate(chain, angles, settings).is_finished() {
                break;
            }
        }
        self.iterations() - before
    }

    /// Runs to the end (reached or best effort).
    fn finish(&mut self, chain: &Chain, angles: &mut [f64], settings: &SolverSettings) {
        while !self.iterate(chain, angles, settings).is_finished() {}
    }

    /// The way the chain is to bend from the next start on (see [`Bend`]).
    fn set_bend(&mut self, bend: Bend);
    /// The sign the bend asks of the middle joint in this run: +1, −1, or 0 for any.
    fn bend_sign(&self) -> f64;
    /// The target, in the chain's frame.
    fn target(&self) -> Point;
    /// Iterations (angle updates) done so far, over all restarts.
    fn iterations(&self) -> u32;
    /// Distance from the end effector to the target at the last evaluation.
    fn distance(&self) -> f64;
    /// Smallest distance seen in this run.
    fn best_distance(&self) -> f64;
    /// The angle between the last link and the aim at the last evaluation, radians (0
    /// without an aim).
    fn angle_error(&self) -> f64;
    /// The angle error of the best pose, radians.
    fn best_angle_error(&self) -> f64;
    /// The orientation goal from the next start on (`None`: position alone).
    fn set_aim(&mut self, aim: Option<Aim>);
    /// The preferred posture from the next start on (`None`: none).
    fn set_posture(&mut self, posture: Option<&Posture>);
    /// The angles of the best pose seen, radians.
    fn best_angles(&self) -> &[f64];
    /// Where the run stands.
    fn status(&self) -> RunStatus;
    /// How many times this run restarted from another pose.
    fn restarts(&self) -> u32;
    /// The damping λ of the last damped iteration, world units.
    fn damping_used(&self) -> f64;
}
