//! Each chain's state machine: where it stands between ticks and frames ([`Phase`]: running,
//! settled, sleeping) and what it is due for at the next read or frame ([`Due`]). What wakes a sleeping chain is
//! in [`sleep`](crate::plugin::sleep).

/// Where a chain stands between ticks: its run, and whether it sleeps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub(in crate::plugin) enum Phase {
    /// No run stands: none has started yet, or the last was refused (its status says why).
    /// It sleeps from the next frame on.
    #[default]
    Stopped,
    /// A run is under way, or the shown pose still follows its solution.
    Running,
    /// The run has ended and the shown pose is the solver's; it sleeps from the next frame
    /// on. `news`: it ended in this frame, and an [`IkRunEnded`](crate::plugin::IkRunEnded) is due.
    Settled { news: bool },
    /// Asleep: shown as it stands, so that neither a tick nor a frame does anything for it
    /// until something it depends on changes ([`read_due`](crate::plugin::sleep::read_due)). `run`:
    /// whether a run stands (it settled) or none (it stopped).
    Sleeping { run: bool },
}

impl Phase {
    /// Whether a run stands: one started and was not refused.
    pub(in crate::plugin) fn run_stands(self) -> bool {
        !matches!(self, Self::Stopped | Self::Sleeping { run: false })
    }

    pub(in crate::plugin) fn sleeping(self) -> bool {
        matches!(self, Self::Sleeping { .. })
    }

    /// Awake again (to be shown once more, say): a sleeping chain goes back to where it
    /// fell asleep from.
    pub(in crate::plugin) fn wake(&mut self) {
        if let Self::Sleeping { run } = *self {
            *self = if run {
                Self::Settled { news: false }
            } else {
                Self::Stopped
            };
        }
    }

    /// The run refused or dropped: an awake chain stops, a sleeping one stays asleep.
    pub(in crate::plugin) fn stop(&mut self) {
        *self = match *self {
            Self::Sleeping { .. } => Self::Sleeping { run: false },
            _ => Self::Stopped,
        };
    }

    /// Where a run stands after it started or advanced: settled if it has `finished` and
    /// the shown pose has caught up with it (`news` when that is an event to send).
    pub(in crate::plugin) fn of_run(finished: bool, caught_up: bool, news: bool) -> Self {
        if finished && caught_up {
            Self::Settled { news }
        } else {
            Self::Running
        }
    }

    /// The frame's show of an awake chain: `true` while it runs; one that has stopped or
    /// settled falls asleep.
    pub(in crate::plugin) fn runs_on(&mut self) -> bool {
        match *self {
            Self::Running => true,
            Self::Stopped => {
                *self = Self::Sleeping { run: false };
                false
            }
            Self::Settled { .. } => {
                *self = Self::Sleeping { run: true };
                false
            }
            Self::Sleeping { .. } => false,
        }
    }

    /// Takes the news of a run ended in this frame.
    pub(in crate::plugin) fn take_news(&mut self) -> bool {
        match self {
            Self::Settled { news } => std::mem::take(news),
            _ => false,
        }
    }
}

/// What a chain is due for at its next read or frame, whatever its phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub(in crate::plugin) struct Due {
    /// A read, whatever changed (just measured, or a goal removed).
    pub(in crate::plugin) read: bool,
    /// A new run from the shown pose: a joint was edited (taken at this tick).
    pub(in crate::plugin) edited: bool,
    /// Its joints shown again though no angle changed (a new weight, say).
    pub(in crate::plugin) shown: bool,
}
