//! The arm definition people edit: a RON file read with serde, validated into an [`solver::Chain`].
//!
//! Free of Bevy types, so the scene and the command line read arms the same way.

use std::fmt;
use std::path::Path;

use serde::{Deserialize, Serialize};

use bevy_ik2d::solver::{self, MAX_COORDINATE};

/// The arm shipped in `assets/arm.ron`, built into the binary so the scene can always start.
pub const BUILTIN_ARM_RON: &str = include_str!("../assets/arm.ron");

/// Longest chain a file may describe; more links than this is taken for a mistake.
pub const MAX_LINKS: usize = 64;

/// Widest joint range a file may give, degrees (either bound).
pub const MAX_LIMIT_DEG: f64 = 360.0;

/// Upper bound on solver iterations per fixed tick, so that no setting can freeze a frame.
pub const MAX_ITERATIONS_PER_TICK: u32 = 20_000;

/// The presets shipped in `assets/`, as (label, path relative to the crate root).
pub const PRESETS: [(&str, &str); 4] = [
    ("Right arm (report)", "assets/arm.ron"),
    ("Right arm, unconstrained", "assets/arm-unconstrained.ron"),
    ("Left arm (mirror image)", "assets/arm-left.ron"),
    ("Tentacle (12 links)", "assets/arm-long.ron"),
];

/// An arm file as written: see `assets/arm.ron` for a commented example.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmFile {
    /// Display name.
    pub name: String,
    /// Bottom centre of the first link, world units.
    pub base: (f64, f64),
    /// Length of the straight arm, world units; link lengths are ratios scaled to this.
    pub reach: f64,
    /// Where the target starts, world units.
    pub initial_target: (f64, f64),
    /// The world square the window always shows whole.
    pub canvas: CanvasDef,
    /// The links from the base outwards.
    pub links: Vec<LinkDef>,
    /// Solver settings saved with the arm (optional; the scene's defaults otherwise).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub solver: Option<solver::SolverSettings>,
    /// Solver iterations per fixed tick in the scene, 1 to [`MAX_ITERATIONS_PER_TICK`]
    /// (optional; the scene's default otherwise).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub iterations_per_tick: Option<u32>,
}

/// An axis-aligned rectangle of the world, world units.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CanvasDef {
    /// Lower-left corner.
    pub min: (f64, f64),
    /// Upper-right corner.
    pub max: (f64, f64),
}

/// One link of an arm file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkDef {
    /// Display name.
    pub name: String,
    /// Relative length (any positive unit; scaled so the lengths sum to `reach`).
    pub length_ratio: f64,
    /// Drawn width, world units.
    pub width: f64,
    /// Lower joint limit, degrees, **clockwise positive** (the report's convention, which
    /// arm files keep; see [`limits_from_file`]).
    pub min_deg: f64,
    /// Upper joint limit, degrees, clockwise positive.
    pub max_deg: f64,
}

/// What is wrong with one field of a parsed file.
#[derive(Clone, Debug, PartialEq)]
pub struct Problem {
    /// The field, as a path into the file (`links[2].min_deg`).
    pub field: String,
    /// What is wrong and what is expected.
    pub message: String,
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.field, self.message)
    }
}

/// Why an arm file could not be used. Every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum ArmFileError {
    /// The file could not be read.
    #[error("{path}: cannot read the arm file: {source}")]
    Io {
        /// The file.
        path: String,
        /// What the OS said.
        source: std::io::Error,
    },
    /// The text is not a valid arm in RON (syntax, unknown or missing field, wrong type).
    #[error("{path}:{line}:{column}: {message}")]
    Syntax {
        /// The file.
        path: String,
        /// 1-based line of the error.
        line: usize,
        /// 1-based column of the error.
        column: usize,
        /// What the parser said.
        message: String,
    },
    /// The file parsed, but some values cannot make an arm.
    #[error("{path}: {}", problems.iter().map(ToString::to_string).collect::<Vec<_>>().join("; "))]
    Invalid {
        /// The file.
        path: String,
        /// Every problem found, in file order.
        problems: Vec<Problem>,
    },
}

impl ArmFile {
    /// Reads and validates the arm file at `path`.
    pub fn load(path: &Path) -> Result<Self, ArmFileError> {
        let text = std::fs::read_to_string(path).map_err(|source| ArmFileError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Parses and validates RON text; `origin` names it in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Self, ArmFileError> {
        let file: Self = ron::from_str(text).map_err(|e| ArmFileError::Syntax {
            path: origin.to_owned(),
            line: e.span.start.line,
            column: e.span.start.col,
            message: e.code.to_string(),
        })?;
        let problems = file.problems();
        if problems.is_empty() {
            Ok(file)
        } else {
            Err(ArmFileError::Invalid {
                path: origin.to_owned(),
                problems,
            })
        }
    }

    /// The arm built into the binary.
    pub fn builtin() -> Self {
        Self::parse(BUILTIN_ARM_RON, "built-in arm")
            .expect("assets/arm.ron is valid: the test `builtin_arm_is_valid` checks it")
    }

    /// Every value that cannot make an arm, in file order.
    pub fn problems(&self) -> Vec<Problem> {
        let mut out = Vec::new();
        let mut bad = |field: String, message: String| out.push(Problem { field, message });
        self.placement_problems(&mut bad);
        self.link_problems(&mut bad);
        self.solver_problems(&mut bad);
        out
    }

    /// The base, the reach, the first target and the canvas.
    fn placement_problems(&self, bad: &mut impl FnMut(String, String)) {
        // Within ±MAX_COORDINATE (which NaN is not), so that no distance can overflow.
        let finite2 = |p: (f64, f64)| p.0.abs() <= MAX_COORDINATE && p.1.abs() <= MAX_COORDINATE;
        if !finite2(self.base) {
            bad(
                "base".into(),
                format!("must be a finite point within ±1e12, got {:?}", self.base),
            );
        }
        if !(self.reach > 0.0 && self.reach <= MAX_COORDINATE) {
            bad(
                "reach".into(),
                format!("must be a length > 0 and at most 1e12, got {}", self.reach),
            );
        }
        if !finite2(self.initial_target) {
            bad(
                "initial_target".into(),
                format!(
                    "must be a finite point within ±1e12, got {:?}",
                    self.initial_target
                ),
            );
        }
        let c = self.canvas;
        if !(finite2(c.min) && finite2(c.max)) {
            bad(
                "canvas".into(),
                "corners must be finite points within ±1e12".into(),
            );
        } else if !(c.min.0 < c.max.0 && c.min.1 < c.max.1) {
            bad(
                "canvas".into(),
                format!(
                    "is empty: min {:?} must be below and left of max {:?}",
                    c.min, c.max
                ),
            );
        } else if finite2(self.base) && !self.canvas_contains(self.base) {
            bad(
                "canvas".into(),
                format!("does not contain the base {:?}", self.base),
            );
        }
    }

    /// The links: how many, and each one's length, width and limits.
    fn link_problems(&self, bad: &mut impl FnMut(String, String)) {
        if self.links.is_empty() {
            bad("links".into(), "the chain needs at least one link".into());
        }
        if self.links.len() > MAX_LINKS {
            bad(
                "links".into(),
                format!(
                    "has {} links; at most {MAX_LINKS} are supported",
                    self.links.len()
                ),
            );
        }
        for (i, link) in self.links.iter().enumerate() {
            let at = |f: &str| format!("links[{i}].{f}");
            if !(link.length_ratio > 0.0 && link.length_ratio <= MAX_COORDINATE) {
                bad(
                    at("length_ratio"),
                    format!(
                        "must be a number > 0 and at most 1e12, got {}",
                        link.length_ratio
                    ),
                );
            }
            if !(link.width.is_finite() && link.width > 0.0) {
                bad(
                    at("width"),
                    format!("must be a finite width > 0, got {}", link.width),
                );
            }
            for (name, v) in [("min_deg", link.min_deg), ("max_deg", link.max_deg)] {
                if !(v.is_finite() && v.abs() <= MAX_LIMIT_DEG) {
                    bad(
                        at(name),
                        format!(
                            "must be within [-{MAX_LIMIT_DEG}, {MAX_LIMIT_DEG}] degrees, got {v}"
                        ),
                    );
                }
            }
            if link.min_deg > link.max_deg {
                bad(
                    at("min_deg"),
                    format!(
                        "is above max_deg ({} > {}): swap them",
                        link.min_deg, link.max_deg
                    ),
                );
            }
        }
    }

    /// The solver's settings and the iterations a tick.
    fn solver_problems(&self, bad: &mut impl FnMut(String, String)) {
        if let Some(solver) = &self.solver {
            if !(solver.damping.is_finite() && solver.damping >= 0.0) {
                bad(
                    "solver.damping".into(),
                    format!("must be finite and >= 0, got {}", solver.damping),
                );
            }
            if !(solver.step_fraction > 0.0 && solver.step_fraction <= 1.0) {
                bad(
                    "solver.step_fraction".into(),
                    format!("must be in (0, 1], got {}", solver.step_fraction),
                );
            }
            if !(solver.threshold.is_finite() && solver.threshold >= 0.0) {
                bad(
                    "solver.threshold".into(),
                    format!("must be finite and >= 0, got {}", solver.threshold),
                );
            }
        }
        if let Some(per_tick) = self.iterations_per_tick
            && !(1..=MAX_ITERATIONS_PER_TICK).contains(&per_tick)
        {
            bad(
                "iterations_per_tick".into(),
                format!("must be 1 to {MAX_ITERATIONS_PER_TICK}, got {per_tick}"),
            );
        }
    }

    /// Writes this arm as commented-free pretty RON to `path`, atomically: to a temporary
    /// file beside it, then renamed over it, so an interrupted save leaves the old file.
    pub fn save(&self, path: &Path) -> Result<(), ArmFileError> {
        let io = |source| ArmFileError::Io {
            path: path.display().to_string(),
            source,
        };
        let text = ron::ser::to_string_pretty(self, ron::ser::PrettyConfig::default())
            .map_err(|e| io(std::io::Error::other(e.to_string())))?;
        let mut tmp = path.as_os_str().to_owned();
        tmp.push(".tmp");
        let tmp = std::path::PathBuf::from(tmp);
        std::fs::write(
            &tmp,
            format!("// Saved by arm_ik; schema as in assets/arm.ron.\n{text}\n"),
        )
        .map_err(io)?;
        std::fs::rename(&tmp, path).map_err(|e| {
            let _ = std::fs::remove_file(&tmp);
            io(e)
        })
    }

    fn canvas_contains(&self, p: (f64, f64)) -> bool {
        let c = self.canvas;
        (c.min.0..=c.max.0).contains(&p.0) && (c.min.1..=c.max.1).contains(&p.1)
    }

    /// Link lengths in world units: the ratios scaled so that they sum to `reach`.
    pub fn lengths(&self) -> impl Iterator<Item = f64> + '_ {
        let total: f64 = self.links.iter().map(|l| l.length_ratio).sum();
        self.links
            .iter()
            .map(move |l| l.length_ratio / total * self.reach)
    }

    /// The solver's view of this arm, with its limits.
    pub fn chain(&self) -> solver::Chain {
        solver::Chain {
            base: solver::Point::new(self.base.0, self.base.1),
            links: self
                .links
                .iter()
                .zip(self.lengths())
                .map(|(l, length)| solver::Link {
                    length,
                    limits: limits_from_file(l.min_deg, l.max_deg),
                })
                .collect(),
        }
    }
}

// The report's angles, which arm files (and the inspector and command line that show
// them) keep: degrees, clockwise positive. The crate counts radians counter-clockwise, as
// Bevy's `Rot2` and `Quat::from_rotation_z` do; these four functions are the one place the
// two meet.

/// A joint angle in the file's convention (degrees, clockwise positive) as the crate's
/// (radians, counter-clockwise positive).
pub fn angle_from_file(degrees: f64) -> f64 {
    -degrees.to_radians()
}

/// A joint angle in the crate's convention as the file's (degrees, clockwise positive).
pub fn angle_to_file(radians: f64) -> f64 {
    // `+ 0.0` turns the −0 of a zero angle into 0, so that it prints as "0".
    -radians.to_degrees() + 0.0
}

/// A file's `[min_deg, max_deg]` (clockwise positive) as the crate's limits: the range
/// mirrored, so the file's lower bound (furthest counter-clockwise) becomes the upper.
pub fn limits_from_file(min_deg: f64, max_deg: f64) -> solver::Limits {
    solver::Limits {
        min: angle_from_file(max_deg),
        max: angle_from_file(min_deg),
    }
}

/// The crate's limits as a file's `(min_deg, max_deg)`, the inverse of [`limits_from_file`].
pub fn limits_to_file(limits: solver::Limits) -> (f64, f64) {
    (angle_to_file(limits.max), angle_to_file(limits.min))
}

#[cfg(test)]
mod tests;

#[cfg(test)]
mod proptests;
