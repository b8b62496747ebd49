//! `reach --png FILE`: the reachability map as a picture, one pixel a cell, top row first.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicU32;

use clap::Args;

use bevy_ik2d::solver::{Point, reach};

/// Options of `reach`.
#[derive(Debug, Clone, Args)]
pub struct ReachArgs {
    /// The PNG to write.
    #[arg(long, value_name = "FILE")]
    pub png: PathBuf,
    /// Cells (pixels) across and down the canvas, 8 to 1024.
    #[arg(long, default_value_t = 120, value_parser = clap::value_parser!(u32).range(8..=1024))]
    pub size: u32,
    /// Ignore the joint limits.
    #[arg(long)]
    pub unconstrained: bool,
}

/// Runs `reach`; returns the process exit code.
pub fn run(arm: &Path, args: &ReachArgs) -> i32 {
    let file = match super::load_arm(arm) {
        Ok(f) => f,
        Err(code) => return code,
    };
    let grid = reach::Grid {
        min: Point::new(file.canvas.min.0, file.canvas.min.1),
        max: Point::new(file.canvas.max.0, file.canvas.max.1),
        cols: args.size,
        rows: args.size,
    };
    let settings = reach::map_settings(!args.unconstrained);
    let map = reach::reach_map(&file.chain(), grid, &settings, &AtomicU32::new(0), &|| {
        false
    });
    let pixels = crate::view::reach_map::colours(&map, settings.threshold, 255);
    if let Err(e) = write_png(&args.png, args.size, &pixels) {
        eprintln!("error: {}: cannot write the map: {e}", args.png.display());
        return 2;
    }
    let count = |class| {
        map.iter()
            .filter(|&&d| reach::classify(d, settings.threshold) == class)
            .count()
    };
    println!(
        "{}: {}×{} cells, reached {}, near {}, far {}",
        args.png.display(),
        args.size,
        args.size,
        count(reach::Reach::Reached),
        count(reach::Reach::Near),
        count(reach::Reach::Far)
    );
    0
}

fn write_png(path: &Path, size: u32, rgba: &[u8]) -> Result<(), Box<dyn std::error::Error>> {
    let file = std::fs::File::create(path)?;
    let mut encoder = png::Encoder::new(std::io::BufWriter::new(file), size, size);
    encoder.set_color(png::ColorType::Rgba);
    encoder.set_depth(png::BitDepth::Eight);
    encoder.write_header()?.write_image_data(rgba)?;
    Ok(())
}
