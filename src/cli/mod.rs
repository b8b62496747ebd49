//! The command line: with no subcommand the scene opens; `solve` runs the same solver
//! headless and prints the result.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

pub mod reach;
pub mod solve;

/// An interactive inverse-kinematics playground: the arm-ik report's 5-link right arm.
#[derive(Debug, Clone, Parser)]
#[command(version, about)]
pub struct Cli {
    /// Arm definition (RON) to load.
    #[arg(
        long,
        value_name = "FILE",
        default_value = "assets/arm.ron",
        global = true
    )]
    pub arm: PathBuf,
    /// What to do; none opens the scene.
    #[command(subcommand)]
    pub command: Option<Command>,
    /// Options of the scene.
    #[command(flatten)]
    pub scene: SceneOptions,
}

/// The subcommands.
#[derive(Debug, Clone, Subcommand)]
pub enum Command {
    /// Solve for one target or a file of targets, without opening a window.
    Solve(solve::SolveArgs),
    /// Write the reachability map (as the scene's overlay shows it) to a PNG.
    Reach(reach::ReachArgs),
}

/// How the scene's window opens, and what it does by itself (for automation).
#[derive(Debug, Clone, Args)]
pub struct SceneOptions {
    /// Window width, logical pixels.
    #[arg(long, default_value_t = 1280)]
    pub width: u32,
    /// Window height, logical pixels.
    #[arg(long, default_value_t = 800)]
    pub height: u32,
    /// Where screenshots go: taken at `--screenshot-frame`, and on F12 (as PATH-1.png,
    /// PATH-2.png, … beside it).
    #[arg(long, value_name = "PATH")]
    pub screenshot: Option<PathBuf>,
    /// Take a screenshot at this frame (needs `--screenshot`).
    #[arg(long, value_name = "N", requires = "screenshot")]
    pub screenshot_frame: Option<u32>,
    /// Exit after this many frames.
    #[arg(long, value_name = "N")]
    pub exit_after_frames: Option<u32>,
    /// Exit after this many seconds.
    #[arg(long, value_name = "S")]
    pub exit_after_seconds: Option<f64>,
    /// Print frame-time and solver-time figures when the scene exits.
    #[arg(long)]
    pub frame_stats: bool,
    /// Start with the reachability map shown.
    #[arg(long)]
    pub reach_map: bool,
    /// Start with a see-through comparison arm using this method (pseudo-inverse, dls, limit-aware, ccd,
    /// fabrik, transpose, sdls, or two-bone: exact on two joints, limit-aware's step on more).
    #[arg(long, value_name = "METHOD", value_parser = parse_scene_method)]
    pub compare: Option<bevy_ik2d::solver::Method>,
    /// Multisample anti-aliasing: 1 (off, the default: software renderers halve their frame
    /// rate with it), 2 or 4 (smoother edges on a GPU).
    #[arg(long, default_value_t = 1, value_parser = parse_msaa)]
    pub msaa: u32,
}

fn parse_msaa(s: &str) -> Result<u32, String> {
    match s {
        "1" | "2" | "4" => Ok(s.parse().expect("a listed number")),
        _ => Err(format!("{s:?}: use 1 (off), 2 or 4")),
    }
}

fn parse_scene_method(s: &str) -> Result<bevy_ik2d::solver::Method, String> {
    solve::parse_method(s)
}

/// The arm file for a subcommand; on failure the error is printed and the exit code (2)
/// returned.
fn load_arm(path: &std::path::Path) -> Result<crate::arm_file::ArmFile, i32> {
    crate::arm_file::ArmFile::load(path).map_err(|e| {
        eprintln!("error: {e}");
        2
    })
}
