//! How a run stands and how it ended, and the target it refuses.

/// Why a run ended short of its threshold.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "bevy", derive(bevy::reflect::Reflect))]
pub enum EndReason {
    /// The best distance stopped improving (an unreachable target, or stuck on limits).
    Stalled,
    /// The iteration cap was reached.
    IterationCap,
    /// The target lies outside the ring the links can reach at all (farther than the
    /// straight chain, or nearer the base than the folded one) and the tip is as near it
    /// as any pose can be: no iteration or restart can do better.
    OutOfReach,
}

impl EndReason {
    /// `"stalled"`, `"iteration_cap"` or `"out_of_reach"`, as the command line prints it.
    pub fn name(self) -> &'static str {
        match self {
            Self::Stalled => "stalled",
            Self::IterationCap => "iteration_cap",
            Self::OutOfReach => "out_of_reach",
        }
    }

    /// What the ending means for the pose shown, for people.
    pub fn why(self) -> &'static str {
        match self {
            Self::Stalled => "unreachable or held by limits",
            Self::IterationCap => "the run used all its iterations",
            Self::OutOfReach => "as near as any pose gets",
        }
    }
}

/// `stalled`, `iteration cap`, `out of reach`: the ending in words.
impl std::fmt::Display for EndReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.name().replace('_', " "))
    }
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

    /// Why a best effort ended.
    pub fn reason(self) -> Option<EndReason> {
        match self {
            Self::BestEffort(reason) => Some(reason),
            _ => None,
        }
    }
}

/// `moving`, `reached` or `best effort: stalled` (or another [`EndReason`]): the one way a
/// status is put in words, for the inspector, the logs and the command line's text.
impl std::fmt::Display for RunStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Moving => f.write_str("moving"),
            Self::Reached => f.write_str("reached"),
            Self::BestEffort(reason) => write!(f, "best effort: {reason}"),
        }
    }
}

/// A target that cannot be solved for: not finite, or so far out (beyond
/// [`MAX_COORDINATE`](super::MAX_COORDINATE)) that distances to it would overflow.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[error("target ({x}, {y}) is not a finite point within ±1e12 world units")]
pub struct BadTarget {
    /// The rejected x.
    pub x: f64,
    /// The rejected y.
    pub y: f64,
}
