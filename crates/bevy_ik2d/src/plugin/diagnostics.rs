//! Where the IK's time goes, as Bevy diagnostics: [`IkDiagnosticsPlugin`] times each stage
//! of the lone chains' work (gather, start, iterate, follow, write) at every tick and frame,
//! and reports each as a [`Diagnostic`] a game reads from Bevy's `DiagnosticsStore` (or logs
//! with `LogDiagnosticsPlugin`).
//!
//! The stages are timed chain by chain on the threads that run them ([`StageClock`]), so
//! that each figure is the CPU time spent in that stage over every thread, whatever share of
//! the wall clock the threads overlapped. Without the plugin, or with its diagnostics
//! disabled, the clock is off and costs a test a chain.

use bevy::diagnostic::{
    Diagnostic, DiagnosticMeasurement, DiagnosticPath, DiagnosticsStore, RegisterDiagnostic,
};
use bevy::ecs::intern::Interned;
use bevy::ecs::schedule::ScheduleLabel;
use bevy::platform::time::Instant;
use bevy::prelude::*;
use bevy::utils::Parallel;

use crate::plugin::sets::IkSystems;

/// The stages of a chain's work the diagnostics tell apart.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(in crate::plugin) enum Stage {
    /// Finding whether a chain is due, and reading its frame, target, goals and settings.
    Gather,
    /// Starting a new run: its tip, reach and first search bound, in lanes or alone.
    Start,
    /// The run's iterations (the lanes' too, and their hand-over and take-back).
    Iterate,
    /// The shown pose following the solver's under the speed limits, and the status.
    Follow,
    /// The shown angles written to the joints and their `Transform`s, and the runs' ends.
    Write,
}

const STAGES: usize = 5;

/// One thread's timings.
#[derive(Default)]
struct Laps {
    /// When the stage under way began (`None`: no chain is being timed).
    since: Option<Instant>,
    nanos: [u64; STAGES],
}

impl Laps {
    fn add(&mut self, stage: Stage, from: Instant, to: Instant) {
        let ns = to.saturating_duration_since(from).as_nanos();
        self.nanos[stage as usize] += u64::try_from(ns).unwrap_or(u64::MAX);
    }
}

/// The stage clock the plugin's systems time their work with: on only while an
/// [`IkDiagnosticsPlugin`] diagnostic is enabled.
#[derive(Resource, Default)]
pub(in crate::plugin) struct StageClock {
    on: bool,
    laps: Parallel<Laps>,
}

impl StageClock {
    /// Starts timing one chain's work on this thread: what follows up to the next
    /// [`lap`](Self::lap) is that lap's stage.
    #[inline]
    pub(in crate::plugin) fn begin(&self) {
        if self.on {
            self.begin_on();
        }
    }

    // The clock's work is out of line, so that the chains' loops stay as small as they are
    // without it.
    #[cold]
    #[inline(never)]
    fn begin_on(&self) {
        self.laps.scope(|laps| laps.since = Some(Instant::now()));
    }

    /// The time since the last lap (or [`begin`](Self::begin)) goes to `stage`. Outside a
    /// begun chain, nothing.
    #[inline]
    pub(in crate::plugin) fn lap(&self, stage: Stage) {
        if self.on {
            self.lap_on(stage, true);
        }
    }

    /// The time since the last lap goes to `stage`; the next lap starts now if `go_on`.
    #[cold]
    #[inline(never)]
    fn lap_on(&self, stage: Stage, go_on: bool) {
        self.laps.scope(|laps| {
            if let Some(since) = laps.since {
                let now = Instant::now();
                laps.add(stage, since, now);
                laps.since = go_on.then_some(now);
            }
        });
    }

    /// The last lap of a chain's work: the time since the last lap goes to `stage`, and the
    /// thread times nothing more until the next [`begin`](Self::begin).
    #[inline]
    pub(in crate::plugin) fn end(&self, stage: Stage) {
        if self.on {
            self.lap_on(stage, false);
        }
    }

    /// Runs `f`, its time going to `stage` (a block of work, not a chain's: a shard's
    /// iterations, say).
    pub(in crate::plugin) fn time<R>(&self, stage: Stage, f: impl FnOnce() -> R) -> R {
        let span = self.span(stage);
        let out = f();
        drop(span);
        out
    }

    /// A guard whose life (a parallel batch's, say) goes to `stage` when it drops.
    #[inline]
    pub(in crate::plugin) fn span(&self, stage: Stage) -> Span<'_> {
        Span {
            clock: self,
            stage,
            from: if self.on { Some(now()) } else { None },
        }
    }

    /// The time since `from` goes to `stage` (a [`Span`]'s end).
    #[cold]
    #[inline(never)]
    fn add_since(&self, stage: Stage, from: Instant) {
        let to = Instant::now();
        self.laps.scope(|laps| laps.add(stage, from, to));
    }

    /// The time each stage took since the last drain, milliseconds over every thread; the
    /// clock set `on` for what follows.
    fn drain(&mut self, on: bool) -> [f64; STAGES] {
        let mut ms = [0.0; STAGES];
        for laps in self.laps.iter_mut() {
            for (total, ns) in ms.iter_mut().zip(&mut laps.nanos) {
                *total += std::mem::take(ns) as f64 * 1e-6;
            }
            laps.since = None;
        }
        self.on = on;
        ms
    }
}

/// See [`StageClock::span`].
pub(in crate::plugin) struct Span<'a> {
    clock: &'a StageClock,
    stage: Stage,
    from: Option<Instant>,
}

impl Drop for Span<'_> {
    #[inline]
    fn drop(&mut self) {
        if let Some(from) = self.from {
            self.clock.add_since(self.stage, from);
        }
    }
}

#[cold]
#[inline(never)]
fn now() -> Instant {
    Instant::now()
}

/// Reports where the lone chains' time goes, stage by stage, as Bevy diagnostics: CPU
/// milliseconds over every thread in each tick of the plugin's schedule (`ik/tick/…`) and in
/// each frame's step and display (`ik/frame/…`).
///
/// ```no_run
/// use bevy::diagnostic::LogDiagnosticsPlugin;
/// use bevy::prelude::*;
/// use bevy_ik2d::prelude::*;
///
/// App::new()
///     .add_plugins((DefaultPlugins, IkPlugin::default(), IkDiagnosticsPlugin))
///     .add_plugins(LogDiagnosticsPlugin::default())
///     .run();
/// ```
///
/// Add it beside [`IkPlugin`](super::IkPlugin), before or after it. The stages are timed
/// on the threads that run them, a few clock reads a chain: their
/// sum is more than the systems' wall time when threads overlap, and timing adds to it.
/// Disabling every one of its diagnostics (`Diagnostic::is_enabled`) turns the clock off
/// from the next frame. A body's chains ([`IkBody`](super::IkBody)) are not timed.
#[derive(Debug, Default, Clone, Copy)]
pub struct IkDiagnosticsPlugin;

impl IkDiagnosticsPlugin {
    /// A tick's reading of chains: whether each is due, and its frame, target and goals.
    pub const TICK_GATHER: DiagnosticPath = DiagnosticPath::const_new("ik/tick/gather");
    /// A tick's new runs started.
    pub const TICK_START: DiagnosticPath = DiagnosticPath::const_new("ik/tick/start");
    /// A tick's iterations, in lanes or alone.
    pub const TICK_ITERATE: DiagnosticPath = DiagnosticPath::const_new("ik/tick/iterate");
    /// A frame's reading of the chains whose goals moved since the tick.
    pub const FRAME_GATHER: DiagnosticPath = DiagnosticPath::const_new("ik/frame/gather");
    /// A frame's new runs started.
    pub const FRAME_START: DiagnosticPath = DiagnosticPath::const_new("ik/frame/start");
    /// A frame's warm iterations.
    pub const FRAME_ITERATE: DiagnosticPath = DiagnosticPath::const_new("ik/frame/iterate");
    /// A frame's shown poses followed under the speed limits, and the statuses.
    pub const FRAME_FOLLOW: DiagnosticPath = DiagnosticPath::const_new("ik/frame/follow");
    /// A frame's angles written to the joints and their `Transform`s, and the runs' ends.
    pub const FRAME_WRITE: DiagnosticPath = DiagnosticPath::const_new("ik/frame/write");

    /// The tick's paths, by [`Stage`] (follow and write are the frame's).
    const TICK: [Option<DiagnosticPath>; STAGES] = [
        Some(Self::TICK_GATHER),
        Some(Self::TICK_START),
        Some(Self::TICK_ITERATE),
        None,
        None,
    ];

    /// The frame's paths, by [`Stage`].
    const FRAME: [Option<DiagnosticPath>; STAGES] = [
        Some(Self::FRAME_GATHER),
        Some(Self::FRAME_START),
        Some(Self::FRAME_ITERATE),
        Some(Self::FRAME_FOLLOW),
        Some(Self::FRAME_WRITE),
    ];

    /// Every path it reports.
    pub fn paths() -> impl Iterator<Item = DiagnosticPath> {
        Self::TICK.into_iter().chain(Self::FRAME).flatten()
    }
}

impl Plugin for IkDiagnosticsPlugin {
    fn build(&self, app: &mut App) {
        for path in Self::paths() {
            app.register_diagnostic(Diagnostic::new(path).with_suffix("ms"));
        }
        app.init_resource::<StageClock>();
        app.world_mut().resource_mut::<StageClock>().on = true;
        // Where the IK's plugin was added first; else it adds them when it is.
        if let Some(schedule) = app.world().get_resource::<IkSchedule>().map(|s| s.0) {
            add_reports(app, schedule);
        }
    }
}

/// Whether any of the plugin's diagnostics is enabled.
fn wanted(store: &DiagnosticsStore) -> bool {
    IkDiagnosticsPlugin::paths().any(|p| store.get(&p).is_some_and(|d| d.is_enabled))
}

/// The stages' times since the last report, to each enabled diagnostic of `paths`; the clock
/// on for what follows if any is enabled.
fn report(
    clock: &mut StageClock,
    store: Option<ResMut<DiagnosticsStore>>,
    paths: &[Option<DiagnosticPath>; STAGES],
) {
    if !clock.on && store.is_none() {
        return;
    }
    let Some(mut store) = store else {
        clock.drain(false);
        return;
    };
    let on = wanted(&store);
    let ms = clock.drain(on);
    let time = Instant::now();
    for (path, value) in paths.iter().zip(ms) {
        if let Some(diagnostic) = path.as_ref().and_then(|p| store.get_mut(p))
            && diagnostic.is_enabled
        {
            diagnostic.add_measurement(DiagnosticMeasurement { time, value });
        }
    }
}

/// The tick's stages reported, at the end of its `Solve`.
fn report_tick(mut clock: ResMut<StageClock>, store: Option<ResMut<DiagnosticsStore>>) {
    report(&mut clock, store, &IkDiagnosticsPlugin::TICK);
}

/// The frame's stages reported, after its display.
fn report_frame(mut clock: ResMut<StageClock>, store: Option<ResMut<DiagnosticsStore>>) {
    report(&mut clock, store, &IkDiagnosticsPlugin::FRAME);
}

/// The stage clock (off), and its reports where an [`IkDiagnosticsPlugin`] was added first:
/// a game without one runs none of its systems.
pub(in crate::plugin) fn plugin(app: &mut App, schedule: Interned<dyn ScheduleLabel>) {
    app.init_resource::<StageClock>()
        .insert_resource(IkSchedule(schedule));
    if app.is_plugin_added::<IkDiagnosticsPlugin>() {
        add_reports(app, schedule);
    }
}

/// The schedule the IK's plugin solves in, for an [`IkDiagnosticsPlugin`] added after it.
#[derive(Resource, Clone, Copy)]
struct IkSchedule(Interned<dyn ScheduleLabel>);

/// The clock's reports, after the tick's solve in `schedule` and after the frame's display.
fn add_reports(app: &mut App, schedule: Interned<dyn ScheduleLabel>) {
    app.add_systems(schedule, report_tick.after(IkSystems::Solve))
        .add_systems(
            PostUpdate,
            report_frame
                .after(IkSystems::Display)
                .before(TransformSystems::Propagate),
        );
}
