//! The arm definition people edit: a RON file read with serde, validated into an [`ik::Chain`].
//!
//! Free of Bevy types, so the scene and the command line read arms the same way.

use std::fmt;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::ik::{self, MAX_COORDINATE};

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
    pub solver: Option<ik::SolverSettings>,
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
    /// Lower joint limit, degrees, clockwise positive.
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
        out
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
    pub fn chain(&self) -> ik::Chain {
        ik::Chain {
            base: ik::Point::new(self.base.0, self.base.1),
            links: self
                .links
                .iter()
                .zip(self.lengths())
                .map(|(l, length)| ik::Link {
                    length,
                    limits: ik::Limits::from_degrees(l.min_deg, l.max_deg),
                })
                .collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_arm_is_valid() {
        let arm = ArmFile::parse(BUILTIN_ARM_RON, "assets/arm.ron").unwrap();
        assert_eq!(arm.links.len(), 5);
        let chain = arm.chain();
        assert!((chain.reach() - 3.9).abs() < 1e-12);
        let tip = chain.tip(&[0.0; 5]);
        assert!((tip.x - 0.5).abs() < 1e-12 && (tip.y - 2.7).abs() < 1e-12);
    }

    #[test]
    fn syntax_error_names_line_and_column() {
        let err =
            ArmFile::parse("(\n  name: \"x\",\n  base: (0.5 -1.2),\n)", "bad.ron").unwrap_err();
        let text = err.to_string();
        assert!(text.starts_with("bad.ron:3:"), "{text}");
    }

    #[test]
    fn unknown_field_is_named() {
        let text = BUILTIN_ARM_RON.replace("reach:", "rech:");
        let err = ArmFile::parse(&text, "typo.ron").unwrap_err().to_string();
        assert!(err.contains("typo.ron:") && err.contains("rech"), "{err}");
    }

    fn field_errors(edit: impl FnOnce(&mut ArmFile)) -> Vec<String> {
        let mut arm = ArmFile::builtin();
        edit(&mut arm);
        let text = ron::ser::to_string(&arm).unwrap();
        match ArmFile::parse(&text, "edited.ron") {
            Err(ArmFileError::Invalid { path, problems }) => {
                assert_eq!(path, "edited.ron");
                problems.into_iter().map(|p| p.field).collect()
            }
            other => panic!("expected an invalid-value error, got {other:?}"),
        }
    }

    #[test]
    fn bad_values_name_their_fields() {
        let fields = field_errors(|arm| {
            arm.links[1].length_ratio = -1.0;
            arm.links[2].min_deg = 10.0;
            arm.links[2].max_deg = -10.0;
            arm.reach = f64::NAN;
        });
        assert_eq!(
            fields,
            ["reach", "links[1].length_ratio", "links[2].min_deg"],
            "{fields:?}"
        );
    }

    #[test]
    fn each_kind_of_bad_value_is_caught() {
        type Edit = Box<dyn FnOnce(&mut ArmFile)>;
        let cases: Vec<(&str, Edit)> = vec![
            (
                "links[0].length_ratio",
                Box::new(|a| a.links[0].length_ratio = 0.0),
            ),
            (
                "links[0].length_ratio",
                Box::new(|a| a.links[0].length_ratio = f64::INFINITY),
            ),
            ("links[3].width", Box::new(|a| a.links[3].width = 0.0)),
            ("links[4].min_deg", Box::new(|a| a.links[4].min_deg = 50.0)),
            ("links[1].max_deg", Box::new(|a| a.links[1].max_deg = 400.0)),
            (
                "links[1].min_deg",
                Box::new(|a| a.links[1].min_deg = -361.0),
            ),
            ("links", Box::new(|a| a.links.clear())),
            (
                "links",
                Box::new(|a| a.links = vec![a.links[0].clone(); MAX_LINKS + 1]),
            ),
            ("reach", Box::new(|a| a.reach = 0.0)),
            ("canvas", Box::new(|a| a.canvas.max = a.canvas.min)),
            ("canvas", Box::new(|a| a.base = (10.0, 0.0))),
            (
                "initial_target",
                Box::new(|a| a.initial_target = (f64::NAN, 0.0)),
            ),
            (
                "solver.step_fraction",
                Box::new(|a| {
                    a.solver = Some(ik::SolverSettings {
                        step_fraction: 1.5,
                        ..ik::SolverSettings::default()
                    })
                }),
            ),
            (
                "iterations_per_tick",
                Box::new(|a| a.iterations_per_tick = Some(0)),
            ),
        ];
        for (field, edit) in cases {
            let fields = field_errors(edit);
            assert!(
                fields.iter().any(|f| f == field),
                "expected {field}, got {fields:?}"
            );
        }
    }

    #[test]
    fn an_unknown_method_is_named_with_the_ones_there_are() {
        let text = BUILTIN_ARM_RON.replace(
            "\n)",
            "\n    solver: Some((method: \"magic\", damping: 0.1, step_fraction: 1.0, threshold: 0.001,\n        max_iterations: 10, stall_window: 10, constraints: true, restarts: 0)),\n)",
        );
        let err = ArmFile::parse(&text, "m.ron").unwrap_err().to_string();
        assert!(
            err.starts_with("m.ron:") && err.contains("\"magic\"") && err.contains("limit-aware"),
            "{err}"
        );
    }

    #[test]
    fn missing_field_names_it() {
        let text = BUILTIN_ARM_RON.replace("reach: 3.9,", "");
        let err = ArmFile::parse(&text, "short.ron").unwrap_err().to_string();
        assert!(
            err.starts_with("short.ron:") && err.contains("reach"),
            "{err}"
        );
    }

    #[test]
    fn unreadable_file_names_it() {
        let err = ArmFile::load(Path::new("/nonexistent/arm.ron"))
            .unwrap_err()
            .to_string();
        assert!(
            err.starts_with("/nonexistent/arm.ron: cannot read"),
            "{err}"
        );
    }

    #[test]
    fn presets_are_valid() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        for (label, path) in PRESETS {
            let arm = ArmFile::load(&root.join(path)).unwrap_or_else(|e| panic!("{label}: {e}"));
            assert_eq!(arm.name, label);
        }
        let long = ArmFile::load(&root.join("assets/arm-long.ron")).unwrap();
        assert!(long.links.len() >= 10);
    }

    #[test]
    fn save_then_load_gives_the_same_arm_and_leaves_no_temporary_file() {
        let dir = std::env::temp_dir().join(format!("arm_ik-save-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("saved.ron");
        let mut arm = ArmFile::builtin();
        arm.links[2].min_deg = -123.456789;
        arm.solver = Some(ik::SolverSettings {
            method: ik::Method::Dls,
            damping: 0.2,
            step_fraction: 0.05,
            threshold: 1e-4,
            max_iterations: 500,
            stall_window: 30,
            restarts: 3,
            constraints: false,
        });
        arm.iterations_per_tick = Some(16);
        arm.save(&path).unwrap();
        assert_eq!(ArmFile::load(&path).unwrap(), arm);
        let leftovers: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(leftovers, [std::ffi::OsString::from("saved.ron")]);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

#[cfg(test)]
mod proptests {
    use proptest::prelude::*;
    use proptest::test_runner::FileFailurePersistence;

    use super::*;
    use crate::ik::{Point, Run, Solve, SolverSettings};

    /// Values people might type: ordinary ones, zero, negatives, huge, NaN, infinities.
    fn number() -> impl Strategy<Value = f64> {
        prop_oneof![
            6 => -400.0_f64..400.0,
            1 => Just(0.0),
            1 => Just(f64::NAN),
            1 => Just(f64::INFINITY),
            1 => Just(-1e300),
        ]
    }

    fn link() -> impl Strategy<Value = LinkDef> {
        (number(), number(), number(), number()).prop_map(
            |(length_ratio, width, min_deg, max_deg)| LinkDef {
                name: "link".into(),
                length_ratio,
                width,
                min_deg,
                max_deg,
            },
        )
    }

    fn arm() -> impl Strategy<Value = ArmFile> {
        (
            (number(), number()),
            number(),
            (number(), number()),
            (number(), number(), number(), number()),
            prop::collection::vec(link(), 0..12),
        )
            .prop_map(
                |(base, reach, initial_target, (a, b, c, d), links)| ArmFile {
                    name: "generated".into(),
                    base,
                    reach,
                    initial_target,
                    canvas: CanvasDef {
                        min: (a, b),
                        max: (c, d),
                    },
                    links,
                    solver: None,
                    iterations_per_tick: None,
                },
            )
    }

    proptest! {
        #![proptest_config(ProptestConfig {
            cases: 512,
            failure_persistence: Some(Box::new(FileFailurePersistence::WithSource("regressions"))),
            ..ProptestConfig::default()
        })]

        #[test]
        fn any_text_parses_or_errors_without_panicking(text in ".{0,200}") {
            let _ = ArmFile::parse(&text, "fuzz.ron");
        }

        #[test]
        fn generated_files_are_either_rejected_naming_a_field_or_solve_within_limits(
            arm in arm(),
            tx in -5.0_f64..5.0,
            ty in -5.0_f64..5.0,
        ) {
            let text = ron::ser::to_string(&arm).unwrap();
            match ArmFile::parse(&text, "generated.ron") {
                Err(ArmFileError::Invalid { problems, .. }) => {
                    prop_assert!(!problems.is_empty());
                    for p in &problems {
                        prop_assert!(!p.field.is_empty() && !p.message.is_empty());
                    }
                }
                // RON has no literal for some values (NaN round-trips, inf may not): a syntax
                // error with a position is an acceptable answer too.
                Err(ArmFileError::Syntax { line, .. }) => prop_assert!(line >= 1),
                Err(other) => prop_assert!(false, "unexpected {other}"),
                Ok(valid) => {
                    let chain = valid.chain();
                    let mut angles = chain.rest_pose(true);
                    let settings = SolverSettings { max_iterations: 300, ..SolverSettings::default() };
                    let mut run = Run::default();
                    run.start(&chain, &angles, Point::new(tx, ty), &settings).unwrap();
                    run.finish(&chain, &mut angles, &settings);
                    for (a, l) in angles.iter().zip(&chain.links) {
                        prop_assert!(a.is_finite() && l.limits.contains(*a));
                    }
                }
            }
        }
    }
}
