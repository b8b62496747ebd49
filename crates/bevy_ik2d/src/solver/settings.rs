//! The solver's settings and each method's preset, and the constants its rules use.

/// How each iteration turns the error into joint updates.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "bevy", derive(bevy::reflect::Reflect))]
pub enum Method {
    /// The iterative pseudo-inverse (the right inverse Jᵀ(JJᵀ)⁻¹) with a constant damping,
    /// then every angle clamped into its limits: the arm-IK report's method, whose preset
    /// (no damping, 1/100 of the error a step) is the report's. A clamped joint's share of
    /// the step is simply lost. Named `pseudo-inverse`; `report` is taken too.
    PseudoInverse,
    /// Damped least squares whose damping adapts to the pose: λ grows from 0 to `damping`
    /// as the smallest singular value of J falls below a quarter of the reach, and each
    /// iteration's task step and joint step are bounded, so full steps converge in a few
    /// iterations without vibrating. Limits are clamped as in `PseudoInverse`.
    Dls,
    /// `Dls` plus limits handled in the solve: a joint that the step would push past its
    /// limit is held there and removed from the Jacobian, and the step is solved again with
    /// the other joints, in the same iteration; a held joint is freed again when the step
    /// would move it back inside. A run that stalls makes more attempts (up to
    /// `restarts`): one with plain clamping from its start pose, so that it is never worse
    /// than `Dls`, then from pseudo-random in-limit poses; it keeps the best of all.
    #[default]
    LimitAware,
    /// Cyclic coordinate descent: each iteration one sweep from the tip's joint to the
    /// base's, every joint turned to point the tip at the target and clamped into its range
    /// as it is set. Cheap and robust; curls the chain, and stalls where a limit blocks the
    /// turn a joint wants.
    Ccd,
    /// FABRIK (forward and backward reaching): each iteration places the tip on the target
    /// and pulls every joint after it, then puts the base back and pushes them out again,
    /// each joint's range enforced in both passes. Few iterations and no matrices; with
    /// tight limits the passes can pull against each other and stall.
    Fabrik,
    /// The Jacobian transpose: Δθ = α Jᵀe with Buss's step length, then clamped. No
    /// inverse, no singularity trouble, but slow to finish (many small steps near the
    /// target).
    Transpose,
    /// Selectively damped least squares (Buss & Kim): each singular direction of J damped
    /// by how far its joint motion would carry the tip, then clamped. Stable near singular
    /// poses without a damping constant to tune.
    Sdls,
    /// The exact answer for a two-joint chain (law of cosines), bending the way the chain's
    /// [`Bend`](super::Bend) asks: one iteration; with a third joint and an aim, the first
    /// two place the wrist exactly and the third points the last link. Where that pose
    /// breaks a limit, or on other chains, it iterates as `LimitAware`.
    TwoBone,
}

impl Method {
    /// Every method, in the order people read about them.
    pub const ALL: [Self; 8] = [
        Self::PseudoInverse,
        Self::Dls,
        Self::LimitAware,
        Self::Ccd,
        Self::Fabrik,
        Self::Transpose,
        Self::Sdls,
        Self::TwoBone,
    ];

    /// The methods for a chain of any length (every one but `TwoBone`): the ones the
    /// playground's arms race and compare.
    pub const ITERATIVE: [Self; 7] = [
        Self::PseudoInverse,
        Self::Dls,
        Self::LimitAware,
        Self::Ccd,
        Self::Fabrik,
        Self::Transpose,
        Self::Sdls,
    ];

    /// The name used on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            Self::PseudoInverse => "pseudo-inverse",
            Self::Dls => "dls",
            Self::LimitAware => "limit-aware",
            Self::Ccd => "ccd",
            Self::Fabrik => "fabrik",
            Self::Transpose => "transpose",
            Self::Sdls => "sdls",
            Self::TwoBone => "two-bone",
        }
    }

    /// Whether a step that made the distance worse is undone and tried again with more
    /// damping (Levenberg–Marquardt): the adaptive methods; the others step as published.
    pub fn backs_off(self) -> bool {
        matches!(self, Self::Dls | Self::LimitAware | Self::TwoBone)
    }

    /// Whether a stalled run makes more attempts from other poses (up to `restarts`).
    pub fn restarts(self) -> bool {
        matches!(self, Self::LimitAware | Self::TwoBone)
    }

    /// The method called `name`, if any; `report`, the name the arm-IK report's method had,
    /// is [`Method::PseudoInverse`].
    pub fn from_name(name: &str) -> Option<Self> {
        if name == "report" {
            return Some(Self::PseudoInverse);
        }
        Self::ALL.into_iter().find(|m| m.name() == name)
    }

    /// Two lines on the method for help texts: what a step does, and how it keeps the
    /// joint limits.
    pub fn summary(self) -> [&'static str; 2] {
        match self {
            Self::PseudoInverse => [
                "the report's pseudo-inverse, 1/100 of the error a step, undamped",
                "limits: every angle clamped after the step; a clamped joint's share is lost",
            ],
            Self::Dls => [
                "damped least squares, damping adapted to the pose, steps bounded",
                "limits: clamped after the step, as the report's",
            ],
            Self::LimitAware => [
                "DLS solving only with the joints free to move; restarts when stuck",
                "limits: a joint pushed past one is held there and the step solved without it",
            ],
            Self::Ccd => [
                "cyclic coordinate descent: each joint in turn, tip to base, aims the tip",
                "limits: each joint clamped as it is turned, before the next one aims",
            ],
            Self::Fabrik => [
                "forward and backward reaching over joint positions: no Jacobian",
                "limits: each joint's range enforced in both passes",
            ],
            Self::Transpose => [
                "Jacobian transpose with Buss's step length: no inverse, many small steps",
                "limits: clamped after the step",
            ],
            Self::Sdls => [
                "selectively damped least squares: each singular direction damped alone",
                "limits: clamped after the step",
            ],
            Self::TwoBone => [
                "two joints: the exact pose by the law of cosines, bent the way asked",
                "limits: where the exact pose breaks one, limit-aware's iterations instead",
            ],
        }
    }
}

/// Written by its name (`"limit-aware"`), as people type it in arm files.
#[cfg(feature = "serde")]
impl serde::Serialize for Method {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.serialize_str(self.name())
    }
}

#[cfg(feature = "serde")]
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
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
#[cfg_attr(feature = "bevy", derive(bevy::reflect::Reflect))]
pub struct SolverSettings {
    /// The update rule.
    pub method: Method,
    /// Damping. `PseudoInverse`: the constant λ, world units (0 is the report's undamped method).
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
    /// the joints stop moving ([`STILL_MOTION`]), or as out of reach when the target is
    /// beyond the ring the links can reach and the tip is as near as any pose gets; 0 turns
    /// these checks off (the report's run to the cap).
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
/// its limits into a local minimum. It ends its attempt there, which for a paced run
/// ([`ChainRun`](super::ChainRun)) starts the full-step search, instead of letting the arm
/// crawl for thousands of visible iterations.
pub const ANIMATED_STALL_SHARE: f64 = 0.1;

/// A run whose largest joint change in one iteration falls below this (radians) has come to
/// rest short of its target (held by limits, or the best it can do) and ends as stalled.
pub const STILL_MOTION: f64 = 1e-10;

/// Adaptive damping starts when J's smallest singular value falls below this share of the
/// chain's reach.
pub(super) const SINGULAR_REGION: f64 = 0.25;

/// `Dls` and `LimitAware` ask at most this share of the reach of one iteration…
pub(super) const MAX_TASK_STEP: f64 = 0.5;

/// …and turn no joint by more than this in one iteration, radians.
pub(super) const MAX_JOINT_STEP: f64 = 0.5;

/// A rejected step (one that increased the distance) adds at least this damping, as a share
/// of reach², growing tenfold per rejection; accepted steps shrink it threefold.
pub(super) const MIN_BOOST: f64 = 1e-4;

/// Damping beyond this share of reach² finds no descent: the run has stalled.
pub(super) const MAX_BOOST: f64 = 1e8;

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
            method: Method::PseudoInverse,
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
    pub fn at_full_steps(&self) -> Self {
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

    /// Whether these are the same settings as `other`, value for value: a NaN is the same
    /// as itself (`==` would call a NaN setting an edit at every look).
    pub fn same_as(&self, other: &Self) -> bool {
        let key = |s: &Self| {
            let Self {
                method,
                damping,
                step_fraction,
                threshold,
                max_iterations,
                stall_window,
                constraints,
                restarts,
            } = *s;
            let floats = [damping, step_fraction, threshold].map(f64::to_bits);
            (
                method,
                floats,
                max_iterations,
                stall_window,
                constraints,
                restarts,
            )
        };
        key(self) == key(other)
    }

    /// Each method's own preset: the report's for `PseudoInverse`, full steps for the others.
    pub fn for_method(method: Method) -> Self {
        match method {
            Method::PseudoInverse => Self::report(),
            Method::Dls
            | Method::LimitAware
            | Method::Ccd
            | Method::Fabrik
            | Method::Transpose
            | Method::Sdls
            | Method::TwoBone => Self {
                method,
                damping: 0.13,
                step_fraction: 1.0,
                threshold: 1e-3,
                max_iterations: 10_000,
                stall_window: 20,
                constraints: true,
                restarts: if method.restarts() { 12 } else { 0 },
            },
        }
    }
}
