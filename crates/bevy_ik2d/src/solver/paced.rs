//! A chain's run as a game paces it: a [`Run`], and — for an animated
//! `limit-aware` run (a step fraction below 1) that stalls — a search at full steps, spread
//! over the run's later iterations, then a glide to the pose the search found.
//!
//! A [`Run`] knows nothing of pacing: at a step fraction below 1 it would
//! replay its restarts one slow step at a time. Animated in a game or the playground, that
//! is seconds of an arm crawling along its limits; instead the visible run here makes no
//! restarts itself, and when it stalls the restarts are made by a full-step search while
//! the arm holds still, after which the arm moves to the best pose found in joint space.
//! The plugin solves every chain with one; the benchmark drives it as the plugin does.

use std::ops::{Deref, DerefMut};
use std::sync::LazyLock;

use super::chain::{Chain, Point};
use super::goals::{Aim, Bend, Posture};
use super::interface::Solve;
use super::lanes::{LaneStatus, Lanes};
use super::run::{Attempt, Run, carried_restarts, check_target};
use super::settings::SolverSettings;
use super::status::{BadTarget, EndReason, RunStatus};

/// While gliding to a pose found by the search, no joint turns more than this per iteration,
/// radians (at 8 iterations a tick, 64 ticks a second: about 10 rad/s).
const GLIDE_STEP: f64 = 0.02;

/// The search takes this many of its full-step iterations for each iteration of the run
/// (1,024 a tick at the playground's 8), so that no tick pays for a whole search: the
/// median search (about 220 iterations) ends within the tick it starts in, a long one
/// (10,000) within ten ticks, while the arm holds still.
const SEARCH_CHUNK: u32 = 128;

/// What the next iteration of a [`ChainRun`] does.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    /// Jacobian steps of the visible run.
    Stepping,
    /// A share of the full-step search; why the visible run ended.
    Searching(EndReason),
    /// A step of the glide to the search's pose.
    Gliding,
}

/// A chain's run: see the module's documentation.
#[derive(Clone, Debug)]
pub struct ChainRun {
    run: LazyRun,
    /// The full-step search, only while one runs: its restarts and best poses are memory
    /// most chains never need.
    search: Option<Box<Run>>,
    /// The search's restarts, as it last left them (read without touching its memory).
    search_restarts: u32,
    search_angles: Vec<f64>,
    phase: Phase,
    /// Iterations of the search and the glide, beyond the visible run's.
    extra_iterations: u32,
    status: RunStatus,
    /// Whether the figures below are this run's own (the search's end, the glide) rather
    /// than the visible run's, which are read from it while it steps.
    own: bool,
    best_distance: f64,
    best_angles: Vec<f64>,
    distance: f64,
    /// A run solved in [`Lanes`] rather than by `run`: its target and iterations, as the
    /// lanes last gave them (its distances and best pose are the own figures above).
    lanes: Option<InLanes>,
    /// The pose a run in lanes started from.
    lane_start: Vec<f64>,
}

/// A chain's single-chain [`Run`], allocated by the first call that changes it: a chain
/// whose runs are all solved in lanes holds none, and reads an idle run's figures.
#[derive(Clone, Debug, Default)]
struct LazyRun(Option<Box<Run>>);

/// What a [`LazyRun`] not allocated reads as.
static IDLE_RUN: LazyLock<Run> = LazyLock::new(Run::default);

impl Deref for LazyRun {
    type Target = Run;

    fn deref(&self) -> &Run {
        self.0.as_deref().unwrap_or(&IDLE_RUN)
    }
}

impl DerefMut for LazyRun {
    fn deref_mut(&mut self) -> &mut Run {
        self.0.get_or_insert_with(Box::default)
    }
}

/// What a [`ChainRun`] keeps of a run in lanes beside its own figures.
#[derive(Clone, Copy, Debug)]
struct InLanes {
    target: Point,
    iterations: u32,
    /// The restarts it took over from the run before it, as a [`Run`] started where that
    /// one stood would (the lanes make none).
    restarts: u32,
}

impl Default for ChainRun {
    fn default() -> Self {
        Self {
            run: LazyRun::default(),
            search: None,
            search_restarts: 0,
            search_angles: Vec::new(),
            phase: Phase::Stepping,
            extra_iterations: 0,
            status: RunStatus::Reached,
            own: false,
            best_distance: 0.0,
            best_angles: Vec::new(),
            distance: 0.0,
            lanes: None,
            lane_start: Vec::new(),
        }
    }
}

/// Whether a run with `settings` searches at full steps when it stalls.
fn searches(settings: &SolverSettings) -> bool {
    settings.method.restarts() && settings.step_fraction < 1.0 && settings.restarts > 0
}

/// The settings of the visible run: an animated `limit-aware` run leaves its restarts to
/// the search.
fn visible(settings: &SolverSettings) -> SolverSettings {
    if searches(settings) {
        SolverSettings {
            restarts: 0,
            ..*settings
        }
    } else {
        *settings
    }
}

impl Solve for ChainRun {
    fn target(&self) -> Point {
        match &self.lanes {
            Some(lanes) => lanes.target,
            None => self.run.target(),
        }
    }

    fn iterations(&self) -> u32 {
        match &self.lanes {
            Some(lanes) => lanes.iterations,
            None => self.run.iterations().saturating_add(self.extra_iterations),
        }
    }

    fn distance(&self) -> f64 {
        if self.own {
            self.distance
        } else {
            self.run.distance()
        }
    }

    fn best_distance(&self) -> f64 {
        if self.own {
            self.best_distance
        } else {
            self.run.best_distance()
        }
    }

    // A run in lanes has no aim: its angle errors are 0.
    fn angle_error(&self) -> f64 {
        if self.lanes.is_some() {
            0.0
        } else {
            self.run.angle_error()
        }
    }

    fn best_angle_error(&self) -> f64 {
        if self.lanes.is_some() {
            0.0
        } else {
            self.run.best_angle_error()
        }
    }

    // The goals' setters leave the runs as they are when asked for what they hold (each
    // run's own setter would change nothing then). A search takes the visible run's goals
    // when it begins.
    fn set_posture(&mut self, posture: Option<&Posture>) {
        if posture.filter(|p| p.weight > 0.0) == self.run.posture() {
            return;
        }
        self.run.set_posture(posture);
        if let Some(search) = &mut self.search {
            search.set_posture(posture);
        }
    }

    fn set_aim(&mut self, aim: Option<Aim>) {
        if aim == self.run.aim() {
            return;
        }
        self.run.set_aim(aim);
        if let Some(search) = &mut self.search {
            search.set_aim(aim);
        }
    }

    fn best_angles(&self) -> &[f64] {
        if self.own {
            &self.best_angles
        } else {
            self.run.best_angles()
        }
    }

    fn status(&self) -> RunStatus {
        self.status
    }

    fn restarts(&self) -> u32 {
        // Lanes run a first attempt only: a run that would restart leaves them.
        match &self.lanes {
            Some(lanes) => lanes.restarts,
            None => self.run.restarts().max(self.search_restarts),
        }
    }

    /// The lanes keep no damping of their own to report: 0 for a run in lanes.
    fn damping_used(&self) -> f64 {
        if self.lanes.is_some() {
            0.0
        } else {
            self.run.damping_used()
        }
    }

    fn set_bend(&mut self, bend: Bend) {
        if bend == self.run.bend() {
            return;
        }
        self.run.set_bend(bend);
        if let Some(search) = &mut self.search {
            search.set_bend(bend);
        }
    }

    fn bend_sign(&self) -> f64 {
        self.run.bend_sign()
    }

    fn start(
        &mut self,
        chain: &Chain,
        angles: &[f64],
        target: Point,
        settings: &SolverSettings,
    ) -> Result<RunStatus, BadTarget> {
        if let Some(lanes) = self.lanes {
            // The run before was solved in lanes: the new one follows on from it.
            self.run
                .follow_on(self.status == RunStatus::Moving, lanes.restarts);
        }
        let status = self.run.start(chain, angles, target, &visible(settings))?;
        // A search the last run left unfinished is over, as is a run in lanes.
        self.search = None;
        self.lanes = None;
        self.phase = Phase::Stepping;
        self.extra_iterations = 0;
        self.own = false;
        self.status = status;
        Ok(status)
    }

    fn iterate(
        &mut self,
        chain: &Chain,
        angles: &mut [f64],
        settings: &SolverSettings,
    ) -> RunStatus {
        if self.lanes.is_some() {
            // Its iterations are the lanes' to run.
            return self.status;
        }
        self.step(chain, angles, settings, &visible(settings))
    }
}

impl ChainRun {
    /// The pose the current run started from.
    pub fn start_angles(&self) -> &[f64] {
        if self.lanes.is_some() {
            &self.lane_start
        } else {
            self.run.start_angles()
        }
    }

    /// A new run to be solved in [`Lanes`] from `angles` towards `target`: only recorded
    /// here (the caller starts it in its lanes), it is `Moving` until
    /// [`take_lanes`](Self::take_lanes) says otherwise, and refuses the targets
    /// [`start`](Solve::start) refuses. Its goals are those last set (a run in lanes has
    /// no bend, aim or posture); `settings` are those it runs with.
    pub fn start_in_lanes(
        &mut self,
        angles: &[f64],
        target: Point,
        settings: &SolverSettings,
    ) -> Result<(), BadTarget> {
        check_target(target)?;
        // A run started where one still moving stands goes on with its restarts, as
        // `Run::start` has it.
        let (moving, restarts) = match &self.lanes {
            Some(lanes) => (self.status == RunStatus::Moving, lanes.restarts),
            None => (self.run.status() == RunStatus::Moving, self.run.restarts()),
        };
        let restarts = carried_restarts(moving, restarts, settings);
        self.search = None;
        self.phase = Phase::Stepping;
        self.extra_iterations = 0;
        self.lanes = Some(InLanes {
            target,
            iterations: 0,
            restarts,
        });
        self.lane_start.clear();
        self.lane_start.extend_from_slice(angles);
        self.own = true;
        self.status = RunStatus::Moving;
        // Until the lanes report, the start is the best pose there is, at a distance not
        // measured yet.
        self.distance = f64::INFINITY;
        self.best_distance = f64::INFINITY;
        self.best_angles.clear();
        self.best_angles.extend_from_slice(angles);
        Ok(())
    }

    /// Whether the current run is solved in lanes.
    pub fn in_lanes(&self) -> bool {
        self.lanes.is_some()
    }

    /// A run in lanes that cannot go on there starts again on its own, from its start pose
    /// (into `angles`) on `chain` with `settings`, as [`start`](Solve::start) starts it;
    /// any other run is left as it is.
    pub fn leave_lanes(&mut self, chain: &Chain, angles: &mut [f64], settings: &SolverSettings) {
        let Some(InLanes { target, .. }) = self.lanes else {
            return;
        };
        let start = std::mem::take(&mut self.lane_start);
        angles.copy_from_slice(&start);
        // The target was accepted when the run started in lanes.
        let _ = self.start(chain, &start, target, settings);
        self.lane_start = start;
    }

    /// Takes where the run in `slot` of `lanes` stands after a tick of `budget`
    /// iterations: its angles into `angles`, its status, iterations, distances and best
    /// pose into this run. A lane handed over to the search ([`LaneStatus::Search`], or
    /// [`Empty`](LaneStatus::Empty)) leaves the lanes: this run goes on as a single-chain
    /// run on `chain` with `settings` for the rest of the tick's budget, from the end of
    /// the lane's first attempt ([`LaneReport::resume`](super::lanes::LaneReport)) as it
    /// would have gone on alone, or else from the start pose.
    pub fn take_lanes(
        &mut self,
        lanes: &Lanes,
        slot: usize,
        chain: &Chain,
        angles: &mut [f64],
        settings: &SolverSettings,
        budget: u32,
    ) -> LaneStatus {
        let Some(state) = &mut self.lanes else {
            return LaneStatus::Empty;
        };
        self.best_angles.resize(angles.len(), 0.0);
        let before = state.iterations;
        let report = lanes.read(slot, angles, &mut self.best_angles);
        state.iterations = report.iterations;
        self.distance = report.distance;
        self.best_distance = report.best_distance;
        match report.status {
            LaneStatus::Moving => self.status = RunStatus::Moving,
            LaneStatus::Ended(status) => self.status = status,
            // A slot emptied under the run (never from the plugin, which owns its slots)
            // starts again on its own too.
            LaneStatus::Search | LaneStatus::Empty => {
                let InLanes {
                    target, restarts, ..
                } = *state;
                // An empty slot's report has no attempt to resume.
                let left = match report.resume {
                    Some(reason) => {
                        self.run.follow_on(restarts > 0, restarts);
                        let attempt = Attempt {
                            start: &self.lane_start,
                            target,
                            iterations: report.iterations,
                            best: &self.best_angles,
                            best_distance: report.best_distance,
                            attempt_best: report.attempt_best,
                            reason,
                        };
                        let status =
                            self.run
                                .resume_attempt(chain, &visible(settings), &attempt, angles);
                        self.lanes = None;
                        self.own = false;
                        self.status = status;
                        // The lane's calls this tick: one a step, and one more for the call
                        // that ended the attempt without a step.
                        let steps = report.iterations.saturating_sub(before);
                        budget.saturating_sub(steps + u32::from(!report.stepped_last))
                    }
                    None => {
                        self.leave_lanes(chain, angles, settings);
                        budget
                    }
                };
                self.advance(chain, angles, settings, left);
            }
        }
        report.status
    }

    /// Whether the arm holds still while the run searches at full steps for a better pose.
    pub fn searching(&self) -> bool {
        matches!(self.phase, Phase::Searching(_))
    }

    /// One iteration, with `shown` the visible run's settings.
    fn step(
        &mut self,
        chain: &Chain,
        angles: &mut [f64],
        settings: &SolverSettings,
        shown: &SolverSettings,
    ) -> RunStatus {
        if self.status.is_finished() {
            return self.status;
        }
        match self.phase {
            Phase::Stepping => {
                let status = self.run.iterate(chain, angles, shown);
                self.status = status;
                match status {
                    // Out of reach, no search can do better; with an aim, the search (which
                    // ranks poses by their distance alone) is left out.
                    RunStatus::BestEffort(reason)
                        if reason != EndReason::OutOfReach
                            && self.run.aim().is_none()
                            && searches(settings) =>
                    {
                        self.begin_search(chain, settings, reason)
                    }
                    _ => status,
                }
            }
            Phase::Searching(reason) => self.search_step(chain, angles, settings, reason),
            Phase::Gliding => self.glide(chain, angles, settings),
        }
    }

    /// Takes the visible run's figures as this run's own, from here on.
    fn own_figures(&mut self) {
        self.own = true;
        self.distance = self.run.distance();
        self.best_distance = self.run.best_distance();
        self.best_angles.clear();
        self.best_angles.extend_from_slice(self.run.best_angles());
    }

    /// The visible run stalled: search from its start pose at full steps, with its restarts.
    fn begin_search(
        &mut self,
        chain: &Chain,
        settings: &SolverSettings,
        reason: EndReason,
    ) -> RunStatus {
        self.search_angles.clear();
        self.search_angles
            .extend_from_slice(self.run.start_angles());
        let mut search = Box::new(Run::default());
        search.set_posture(self.run.posture());
        search.set_aim(self.run.aim());
        search.set_bend(self.run.bend());
        // The target was accepted when the run started.
        let _ = search.start(
            chain,
            &self.search_angles,
            self.run.target(),
            &settings.at_full_steps(),
        );
        self.search_restarts = search.restarts();
        self.search = Some(search);
        self.own_figures();
        self.phase = Phase::Searching(reason);
        self.status = RunStatus::Moving;
        self.status
    }

    /// One share of the search; when it is over, the glide to what it found (if better),
    /// or the end of the run in its best pose.
    fn search_step(
        &mut self,
        chain: &Chain,
        angles: &mut [f64],
        settings: &SolverSettings,
        reason: EndReason,
    ) -> RunStatus {
        let full = settings.at_full_steps();
        let Some(search) = &mut self.search else {
            // Never: a search phase has its search. End in the run's best pose.
            self.phase = Phase::Stepping;
            angles[..self.best_angles.len()].copy_from_slice(&self.best_angles);
            self.status = RunStatus::BestEffort(reason);
            return self.status;
        };
        let done = search.advance(chain, &mut self.search_angles, &full, SEARCH_CHUNK);
        self.search_restarts = search.restarts();
        self.extra_iterations = self.extra_iterations.saturating_add(done);
        if !search.status().is_finished() {
            return self.status;
        }
        let found = search.best_distance() < self.best_distance;
        if found {
            self.search_angles.clear();
            self.search_angles.extend_from_slice(search.best_angles());
        }
        self.search = None;
        if found {
            self.phase = Phase::Gliding;
            return self.status;
        }
        self.phase = Phase::Stepping;
        angles[..self.best_angles.len()].copy_from_slice(&self.best_angles);
        self.distance = self.best_distance;
        self.status = RunStatus::BestEffort(reason);
        self.status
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
        self.extra_iterations = self.extra_iterations.saturating_add(1);
        self.distance = chain.tip(angles).distance(self.run.target());
        if largest > GLIDE_STEP {
            return self.status;
        }
        self.phase = Phase::Stepping;
        // The search's pose is the best of the run.
        self.best_distance = self.distance;
        self.best_angles.clear();
        self.best_angles.extend_from_slice(angles);
        self.status = if self.distance <= settings.threshold {
            RunStatus::Reached
        } else {
            RunStatus::BestEffort(EndReason::Stalled)
        };
        self.status
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solver::Method;

    /// The report's arm at rest, with the playground's animated settings, starting a run to
    /// `target`.
    fn animated_run(target: Point) -> (Chain, SolverSettings, Vec<f64>, ChainRun) {
        let chain = Chain::report_arm();
        let settings = SolverSettings {
            step_fraction: 0.01,
            stall_window: 200,
            ..SolverSettings::for_method(Method::LimitAware)
        };
        let angles = chain.rest_pose(true);
        let mut run = ChainRun::default();
        run.start(&chain, &angles, target, &settings).unwrap();
        (chain, settings, angles, run)
    }

    /// Straight in front of the rest pose: the animated run bends the hand and finger back
    /// and crawls along their limits. Its stall check must hand over to the full-step
    /// search after a few windows, not let it crawl for thousands of visible iterations.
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

    /// The restarts a chain's run reports are its search's while it searches and after,
    /// into the runs that follow, as the search itself counts them; the search's memory is
    /// held only while it runs.
    #[test]
    fn the_restarts_reported_are_the_searchs_own() {
        let (chain, settings, mut angles, mut run) = animated_run(Point::new(-2.8, 3.8));
        assert!(run.search.is_none());
        let mut searched = 0;
        let mut last = 0;
        while !run.iterate(&chain, &mut angles, &settings).is_finished() {
            if let Some(search) = &run.search {
                assert!(run.searching());
                assert_eq!(run.restarts(), run.run.restarts().max(search.restarts()));
                last = search.restarts();
                searched += 1;
            } else {
                assert!(!run.searching());
            }
        }
        assert!(searched > 0 && last > 0, "the search made no restart");
        assert!(run.search.is_none(), "the search's memory outlived it");
        // The search is the full-step run from the visible run's start, to its end.
        let mut alone = Run::default();
        let mut from = run.start_angles().to_vec();
        alone
            .start(&chain, &from, run.target(), &settings.at_full_steps())
            .unwrap();
        alone.finish(&chain, &mut from, &settings.at_full_steps());
        assert!(alone.restarts() >= last);
        let last = alone.restarts();
        assert_eq!(run.restarts(), run.run.restarts().max(last));
        // A new run, which does not search: the search's count stays what it was.
        run.start(&chain, &angles, chain.tip(&angles), &settings)
            .unwrap();
        while !run.iterate(&chain, &mut angles, &settings).is_finished() {}
        assert!(!run.searching());
        assert_eq!(run.restarts(), run.run.restarts().max(last));
    }

    /// A chain whose runs are solved in lanes holds no single-chain run, goals set to what
    /// it has or not; its first run of its own allocates one.
    #[test]
    fn a_run_in_lanes_holds_no_single_chain_run() {
        let chain = Chain::report_arm();
        let settings = SolverSettings::default();
        let angles = chain.rest_pose(true);
        let target = Point::new(1.8, -0.6);
        let mut run = ChainRun::default();
        run.set_posture(None);
        run.set_aim(None);
        run.set_bend(Bend::Free);
        run.start_in_lanes(&angles, target, &settings).unwrap();
        assert!(run.run.0.is_none());
        assert_eq!(run.status(), RunStatus::Moving);
        assert_eq!(run.target(), target);
        assert_eq!(run.start_angles(), &angles[..]);
        let mut shown = angles.clone();
        run.leave_lanes(&chain, &mut shown, &settings);
        assert!(run.run.0.is_some());
        assert!(!run.in_lanes());
        assert_eq!(run.target(), target);
    }

    /// A run at full steps is the solver's own run, restarts and all.
    #[test]
    fn at_full_steps_the_chain_run_is_the_solvers_run() {
        let chain = Chain::report_arm();
        let settings = SolverSettings::default();
        let target = Point::new(1.8, -0.6);
        let rest = chain.rest_pose(true);
        let (mut a, mut b) = (rest.clone(), rest.clone());
        let mut plain = Run::default();
        plain.start(&chain, &a, target, &settings).unwrap();
        plain.finish(&chain, &mut a, &settings);
        let mut paced = ChainRun::default();
        paced.start(&chain, &b, target, &settings).unwrap();
        while !paced.iterate(&chain, &mut b, &settings).is_finished() {}
        assert_eq!(a, b);
        assert_eq!(plain.iterations(), paced.iterations());
        assert_eq!(plain.restarts(), paced.restarts());
        assert_eq!(plain.status(), paced.status());
    }
}
