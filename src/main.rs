//! Parses the command line, then opens the scene or runs a headless subcommand; all of the
//! program lives in the library.

use clap::Parser;

use arm_ik::cli::{Cli, Command};

fn main() {
    let cli = Cli::parse();
    match &cli.command {
        Some(Command::Solve(args)) => std::process::exit(arm_ik::cli::solve::run(&cli.arm, args)),
        Some(Command::Reach(args)) => std::process::exit(arm_ik::cli::reach::run(&cli.arm, args)),
        None => {
            arm_ik::scene_app(&cli.arm, &cli.scene).run();
        }
    }
}
