//! `solve`: the scene's solver from the command line, one target or a file of them.

use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};

use clap::Args;
use serde::Serialize;

use crate::arm_file::{ArmFile, angle_from_file, angle_to_file};
use crate::targets::{parse_line, parse_point};
use bevy_ik2d::solver::{self, Method, Point, Run, Solve, SolverSettings};

/// Options of `solve`.
#[derive(Debug, Clone, Args)]
pub struct SolveArgs {
    /// One target, `X,Y` in world units.
    #[arg(long, value_name = "X,Y", value_parser = parse_point, allow_hyphen_values = true, conflicts_with = "targets", required_unless_present = "targets")]
    pub target: Option<(f64, f64)>,
    /// A file of targets, one `x y` a line (`#` starts a comment); prints one JSON object a
    /// line, in input order.
    #[arg(long, value_name = "FILE")]
    pub targets: Option<PathBuf>,
    /// The update rule: pseudo-inverse (the report's; `report` works too), dls, limit-aware, ccd, fabrik, transpose, sdls, or two-bone
    /// (exact on two joints; on the arm's five, limit-aware's step wherever it is not).
    #[arg(long, default_value = "limit-aware", value_parser = parse_method)]
    pub method: Method,
    /// Start from these joint angles, degrees, clockwise positive as in arm files,
    /// comma-separated (default: the rest pose).
    #[arg(
        long,
        value_name = "DEG,…",
        allow_hyphen_values = true,
        value_delimiter = ','
    )]
    pub from: Option<Vec<f64>>,
    /// Distance that counts as reached, world units (default: the method's own).
    #[arg(long)]
    pub tolerance: Option<f64>,
    /// Iteration cap (default: the method's own).
    #[arg(long)]
    pub max_iterations: Option<u32>,
    /// Ignore the joint limits.
    #[arg(long)]
    pub unconstrained: bool,
    /// Print JSON instead of text (always on with `--targets`).
    #[arg(long)]
    pub json: bool,
}

pub(super) fn parse_method(s: &str) -> Result<Method, String> {
    Method::from_name(s).ok_or_else(|| {
        let names: Vec<&str> = Method::ALL.iter().map(|m| m.name()).collect();
        format!("unknown method {s:?}; use one of {}", names.join(", "))
    })
}

/// One solved target, as printed.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Solution {
    /// The target, world units.
    pub target: [f64; 2],
    /// Final joint angles, degrees, clockwise positive (as arm files count them).
    pub angles_deg: Vec<f64>,
    /// Final end effector, world units.
    pub tip: [f64; 2],
    /// Final distance to the target, world units.
    pub distance: f64,
    /// Iterations used.
    pub iterations: u32,
    /// `"reached"` or `"best_effort"`.
    pub status: &'static str,
    /// Why a best effort ended: `"stalled"`, `"iteration_cap"` or `"out_of_reach"`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<&'static str>,
    /// Restarts from other poses used.
    pub restarts: u32,
    /// The method.
    pub method: &'static str,
}

/// Solves `target` from `start` on `chain`.
pub fn solve_one(
    chain: &solver::Chain,
    start: &[f64],
    target: Point,
    settings: &SolverSettings,
) -> Result<Solution, String> {
    let mut angles = start.to_vec();
    let mut run = Run::default();
    run.start(chain, &angles, target, settings)
        .map_err(|e| e.to_string())?;
    run.finish(chain, &mut angles, settings);
    let tip = chain.tip(&angles);
    let status = run.status();
    Ok(Solution {
        target: [target.x, target.y],
        angles_deg: angles.iter().map(|&a| angle_to_file(a)).collect(),
        tip: [tip.x, tip.y],
        distance: tip.distance(target),
        iterations: run.iterations(),
        status: status.name(),
        reason: status.reason().map(solver::EndReason::name),
        restarts: run.restarts(),
        method: settings.method.name(),
    })
}

/// The settings `args` ask for.
pub fn settings(args: &SolveArgs) -> SolverSettings {
    let mut s = SolverSettings::for_method(args.method);
    if let Some(t) = args.tolerance {
        s.threshold = t.max(0.0);
    }
    if let Some(n) = args.max_iterations {
        s.max_iterations = n;
    }
    s.constraints = !args.unconstrained;
    s
}

/// The start pose: `--from` in degrees, checked against the chain, or the rest pose.
pub fn start_pose(
    chain: &solver::Chain,
    file: &ArmFile,
    from: Option<&[f64]>,
    constraints: bool,
) -> Result<Vec<f64>, String> {
    let Some(from) = from else {
        return Ok(chain.rest_pose(constraints));
    };
    if from.len() != chain.len() {
        return Err(format!(
            "--from has {} angles; the arm has {} joints",
            from.len(),
            chain.len()
        ));
    }
    let mut out = Vec::with_capacity(from.len());
    for ((deg, link), def) in from.iter().zip(&chain.links).zip(&file.links) {
        let a = angle_from_file(*deg);
        if !a.is_finite() {
            return Err(format!("--from: {} angle {deg} is not finite", def.name));
        }
        if constraints && !link.limits.contains(a) {
            return Err(format!(
                "--from: {} angle {deg}° is outside its limits [{}°, {}°]",
                def.name, def.min_deg, def.max_deg
            ));
        }
        out.push(a);
    }
    Ok(out)
}

/// Runs `solve`; returns the process exit code.
pub fn run(arm: &Path, args: &SolveArgs) -> i32 {
    let file = match super::load_arm(arm) {
        Ok(f) => f,
        Err(code) => return code,
    };
    let chain = {
        let mut c = file.chain();
        if args.unconstrained {
            for l in &mut c.links {
                l.limits = solver::Limits::FREE;
            }
        }
        c
    };
    let settings = settings(args);
    let start = match start_pose(&chain, &file, args.from.as_deref(), settings.constraints) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return 2;
        }
    };
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    if let Some(path) = &args.targets {
        return run_batch(path, &chain, &start, &settings, &mut out);
    }
    let Some((x, y)) = args.target else {
        eprintln!("error: give --target X,Y or --targets FILE");
        return 2;
    };
    match solve_one(&chain, &start, Point::new(x, y), &settings) {
        Ok(s) if args.json => {
            let _ = writeln!(
                out,
                "{}",
                serde_json::to_string(&s).expect("a solution serializes")
            );
            0
        }
        Ok(s) => {
            let _ = write_text(&mut out, &file, &s);
            0
        }
        Err(e) => {
            eprintln!("error: {e}");
            2
        }
    }
}

fn write_text(out: &mut impl Write, file: &ArmFile, s: &Solution) -> std::io::Result<()> {
    writeln!(out, "method      {}", s.method)?;
    writeln!(out, "target      ({}, {})", s.target[0], s.target[1])?;
    match s.reason {
        Some(r) => writeln!(out, "status      {} ({r})", s.status)?,
        None => writeln!(out, "status      {}", s.status)?,
    }
    writeln!(out, "distance    {}", s.distance)?;
    writeln!(out, "iterations  {}", s.iterations)?;
    writeln!(out, "restarts    {}", s.restarts)?;
    writeln!(out, "tip         ({}, {})", s.tip[0], s.tip[1])?;
    writeln!(out, "angles (degrees, clockwise positive):")?;
    for (def, a) in file.links.iter().zip(&s.angles_deg) {
        writeln!(out, "  {:<16} {a}", def.name)?;
    }
    Ok(())
}

/// Solves every line of `path`; a bad line prints `{"line": N, "error": "…"}` and the batch
/// goes on. Returns 0 when every line solved, 1 when some line was bad, 2 when the file
/// could not be read.
fn run_batch(
    path: &Path,
    chain: &solver::Chain,
    start: &[f64],
    settings: &SolverSettings,
    out: &mut impl Write,
) -> i32 {
    let file = match std::fs::File::open(path) {
        Ok(f) => f,
        Err(e) => {
            eprintln!(
                "error: {}: cannot read the targets file: {e}",
                path.display()
            );
            return 2;
        }
    };
    let mut code = 0;
    for (i, line) in std::io::BufReader::new(file).lines().enumerate() {
        let number = i + 1;
        let line = match line {
            Ok(l) => l,
            Err(e) => {
                let _ = writeln!(
                    out,
                    "{}",
                    serde_json::json!({"line": number, "error": e.to_string()})
                );
                code = 1;
                continue;
            }
        };
        let Some(point) = parse_line(&line) else {
            continue;
        };
        let result = point
            .map_err(|e| format!("{}:{number}: {e}", path.display()))
            .and_then(|(x, y)| solve_one(chain, start, Point::new(x, y), settings));
        let written = match result {
            Ok(s) => writeln!(
                out,
                "{}",
                serde_json::to_string(&s).expect("a solution serializes")
            ),
            Err(e) => {
                code = 1;
                writeln!(out, "{}", serde_json::json!({"line": number, "error": e}))
            }
        };
        if written.is_err() {
            // Stdout closed (a pipe to `head`, say): nothing more to say.
            return code;
        }
    }
    code
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tip_recomputed_from_printed_angles_matches() {
        let file = ArmFile::builtin();
        let chain = file.chain();
        let start = start_pose(&chain, &file, None, true).unwrap();
        let s = solve_one(
            &chain,
            &start,
            Point::new(-1.2, 0.7),
            &SolverSettings::default(),
        )
        .unwrap();
        let json = serde_json::to_string(&s).unwrap();
        let back: serde_json::Value = serde_json::from_str(&json).unwrap();
        let angles: Vec<f64> = back["angles_deg"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| angle_from_file(v.as_f64().unwrap()))
            .collect();
        let tip = chain.tip(&angles);
        assert!((tip.x - back["tip"][0].as_f64().unwrap()).abs() < 1e-6);
        assert!((tip.y - back["tip"][1].as_f64().unwrap()).abs() < 1e-6);
        assert_eq!(back["status"], "reached");
    }

    #[test]
    fn from_angles_outside_limits_are_refused_with_the_joint_named() {
        let file = ArmFile::builtin();
        let chain = file.chain();
        let err = start_pose(&chain, &file, Some(&[0.0, 0.0, 20.0, 0.0, 0.0]), true).unwrap_err();
        assert!(err.contains("forearm"), "{err}");
        let err = start_pose(&chain, &file, Some(&[0.0]), true).unwrap_err();
        assert!(err.contains("5 joints"), "{err}");
    }
}
