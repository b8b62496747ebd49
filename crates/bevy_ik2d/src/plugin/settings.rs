//! A chain's solver settings as a game writes them: `f32`, as the rest of Bevy, taken into
//! the solver's own `f64` [`SolverSettings`] once, when they are written.

use bevy::prelude::*;

use crate::solver::{Method, SolverSettings};

/// How a chain's solver runs: the update rule and its knobs, on [`IkChain::settings`](super::IkChain).
///
/// Lengths are world units. A value out of its range (a NaN, a negative damping, a step
/// fraction outside (0, 1]) is refused where it is written: the plugin warns once, naming
/// the chain and the field, and the chain keeps the value it had.
///
/// A chain of an [`IkBody`](super::IkBody) takes only `threshold` and `constraints` from
/// here: the body's run has its own iterations and restarts, on the `IkBody`. A chain of a
/// body that sets any other field is told once that it does not apply.
///
/// ```
/// # use bevy_ik2d::prelude::*;
/// // The report's method: undamped pseudo-inverse steps of 1/100 of the error.
/// let report = IkSettings::for_method(Method::PseudoInverse);
/// assert_eq!(report.step_fraction, 0.01);
/// // The default method with a looser threshold, one world unit.
/// let loose = IkSettings { threshold: 1.0, ..IkSettings::default() };
/// # let _ = loose;
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Reflect)]
#[reflect(Debug, Clone, PartialEq, Default)]
pub struct IkSettings {
    /// The update rule. Default: [`Method::LimitAware`] (`two-bone`, exact, on a chain of
    /// two joints).
    pub method: Method,
    /// Damping, ≥ 0. `PseudoInverse`: the constant λ, world units; `Dls`, `LimitAware`: the largest
    /// λ the adaptive damping reaches, as a share of the chain's reach. Default: 0.13 (the
    /// report's preset: 0).
    pub damping: f32,
    /// The share of the remaining error each iteration asks for, in (0, 1]. Default: 1
    /// (the report's: 0.01).
    pub step_fraction: f32,
    /// A run ends reached at or within this distance, world units, ≥ 0. Default: 0.001.
    pub threshold: f32,
    /// A run ends best effort after this many iterations (each attempt's, with restarts).
    /// Default: 10,000.
    pub max_iterations: u32,
    /// A run ends best effort when its best distance has hardly improved over this many
    /// iterations, or its joints stop; 0 turns the checks off. Default: 20 (the report's: 0).
    pub stall_window: u32,
    /// Whether the joints' limits are kept. Default: `true`.
    pub constraints: bool,
    /// `LimitAware`, `TwoBone`: how many more attempts a stalled run makes from other
    /// poses. Default: 12 (0 for the other methods).
    pub restarts: u32,
}

impl Default for IkSettings {
    fn default() -> Self {
        Self::from(&SolverSettings::default())
    }
}

impl IkSettings {
    /// Each method's preset: the report's for [`Method::PseudoInverse`], full steps for the others.
    pub fn for_method(method: Method) -> Self {
        Self::from(&SolverSettings::for_method(method))
    }

    /// The solver's settings these stand for, each value out of its range replaced by
    /// `fallback`'s, with the name of every field replaced. An `f32` is widened through
    /// its shortest decimal form, so that a threshold written as `0.001` is the solver's
    /// `0.001`, not `0.0010000000474974513`.
    pub(super) fn to_solver(self, fallback: &SolverSettings) -> (SolverSettings, Vec<Refused>) {
        let mut refused = Vec::new();
        let mut take = |field: &'static str, value: f32, ok: bool, kept: f64| {
            if ok {
                widen(value)
            } else {
                refused.push(Refused { field, value, kept });
                kept
            }
        };
        let damping = take(
            "damping",
            self.damping,
            self.damping.is_finite() && self.damping >= 0.0,
            fallback.damping,
        );
        let step_fraction = take(
            "step_fraction",
            self.step_fraction,
            self.step_fraction > 0.0 && self.step_fraction <= 1.0,
            fallback.step_fraction,
        );
        let threshold = take(
            "threshold",
            self.threshold,
            self.threshold.is_finite() && self.threshold >= 0.0,
            fallback.threshold,
        );
        let settings = SolverSettings {
            method: self.method,
            damping,
            step_fraction,
            threshold,
            max_iterations: self.max_iterations,
            stall_window: self.stall_window,
            constraints: self.constraints,
            restarts: self.restarts,
        };
        (settings, refused)
    }

    /// Whether these are the same settings as `other`, bit for bit: a NaN written again is
    /// no edit (`==` would call it one at every look).
    pub(super) fn same_as(&self, other: &Self) -> bool {
        let bits = |s: &Self| [s.damping, s.step_fraction, s.threshold].map(f32::to_bits);
        bits(self) == bits(other)
            && Self {
                damping: 0.0,
                step_fraction: 0.0,
                threshold: 0.0,
                ..*self
            } == Self {
                damping: 0.0,
                step_fraction: 0.0,
                threshold: 0.0,
                ..*other
            }
    }
}

/// The solver's settings `written` stands for on chain `entity`, each value out of its range
/// refused with a warning that names the chain and the field: the chain keeps its value in
/// `kept`.
pub(super) fn take(entity: Entity, written: &IkSettings, kept: &SolverSettings) -> SolverSettings {
    let (settings, refused) = written.to_solver(kept);
    for Refused { field, value, kept } in refused {
        warn!(
            "IK chain {entity}: IkChain::settings.{field} = {value} is out of range; keeping {kept}"
        );
    }
    settings
}

/// The iterations a tick `written` stands for on chain `entity`: 0 refused with a warning,
/// the chain keeping `kept`.
pub(super) fn take_budget(entity: Entity, written: u32, kept: u32) -> u32 {
    if written == 0 {
        warn!(
            "IK chain {entity}: IkChain::iterations_per_tick = 0 is out of range (a tick runs at \
             least one iteration; pause with IkControl::paused); keeping {kept}"
        );
        kept
    } else {
        written
    }
}

/// A settings field refused: its name, the value written and the value kept.
pub(super) struct Refused {
    pub(super) field: &'static str,
    pub(super) value: f32,
    pub(super) kept: f64,
}

/// `value` as the `f64` its shortest decimal form names.
fn widen(value: f32) -> f64 {
    value.to_string().parse().unwrap_or(f64::from(value))
}

impl From<&SolverSettings> for IkSettings {
    /// The solver's settings rounded to `f32`.
    fn from(s: &SolverSettings) -> Self {
        Self {
            method: s.method,
            damping: s.damping as f32,
            step_fraction: s.step_fraction as f32,
            threshold: s.threshold as f32,
            max_iterations: s.max_iterations,
            stall_window: s.stall_window,
            constraints: s.constraints,
            restarts: s.restarts,
        }
    }
}

impl From<SolverSettings> for IkSettings {
    fn from(s: SolverSettings) -> Self {
        Self::from(&s)
    }
}

impl From<&IkSettings> for SolverSettings {
    /// The settings widened to the solver's `f64` (as a chain takes them: out-of-range
    /// values become the default's).
    fn from(s: &IkSettings) -> Self {
        s.to_solver(&SolverSettings::default()).0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_preset_comes_back_as_the_solver_wrote_it() {
        for method in Method::ALL {
            let solver = SolverSettings::for_method(method);
            assert_eq!(SolverSettings::from(&IkSettings::from(&solver)), solver);
        }
    }

    #[test]
    fn a_value_out_of_range_is_replaced_and_named() {
        let bad = IkSettings {
            damping: -1.0,
            step_fraction: 0.0,
            threshold: f32::NAN,
            ..IkSettings::for_method(Method::Dls)
        };
        let fallback = SolverSettings::report();
        let (taken, refused) = bad.to_solver(&fallback);
        assert_eq!(taken.damping, fallback.damping);
        assert_eq!(taken.step_fraction, fallback.step_fraction);
        assert_eq!(taken.threshold, fallback.threshold);
        assert_eq!(taken.method, Method::Dls);
        let fields: Vec<_> = refused.iter().map(|r| r.field).collect();
        assert_eq!(fields, ["damping", "step_fraction", "threshold"]);
        let nan = IkSettings {
            threshold: f32::NAN,
            ..default()
        };
        assert!(nan.same_as(&nan));
        assert!(!nan.same_as(&IkSettings::default()));
    }
}
