//! The reachability map: the smallest distance the chain can reach to each point of a grid,
//! under its limits, as the solver finds it.

use std::sync::atomic::{AtomicU32, Ordering};

use super::{Chain, Method, Point, Run, Solve, SolverSettings};

/// A grid of world points over a rectangle, row 0 at the top (as images are stored).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grid {
    /// Lower-left corner of the rectangle, world units.
    pub min: Point,
    /// Upper-right corner, world units.
    pub max: Point,
    /// Cells across.
    pub cols: u32,
    /// Cells down.
    pub rows: u32,
}

impl Grid {
    /// The world point at the centre of cell (`col`, `row`).
    pub fn centre(&self, col: u32, row: u32) -> Point {
        let w = (self.max.x - self.min.x) / f64::from(self.cols);
        let h = (self.max.y - self.min.y) / f64::from(self.rows);
        Point::new(
            self.min.x + (f64::from(col) + 0.5) * w,
            self.max.y - (f64::from(row) + 0.5) * h,
        )
    }
}

/// Distance class of a map cell, for colouring.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reach {
    /// Within the threshold.
    Reached,
    /// Within [`NEAR`].
    Near,
    /// Further.
    Far,
}

/// A cell whose best distance is at most this (world units) counts as near.
pub const NEAR: f64 = 0.25;

/// The class of a best distance `d` for `threshold`.
pub fn classify(d: f64, threshold: f64) -> Reach {
    if d <= threshold {
        Reach::Reached
    } else if d <= NEAR {
        Near
    } else {
        Far
    }
}

use Reach::{Far, Near};

/// The settings the map solves with: the limit-aware method at full steps.
pub fn map_settings(constraints: bool) -> SolverSettings {
    SolverSettings {
        constraints,
        ..SolverSettings::for_method(Method::LimitAware)
    }
}

/// The best distance to one point: the limit-aware solve from the rest pose, and from the
/// previous cell's pose when given (the map scans rows, so neighbours warm-start each other).
pub fn best_distance(
    chain: &Chain,
    target: Point,
    settings: &SolverSettings,
    run: &mut Run,
    rest: &[f64],
    warm: &mut [f64],
) -> f64 {
    let mut best = f64::INFINITY;
    let mut angles = rest.to_vec();
    let warm_start = warm.to_vec();
    for start in [rest, &warm_start[..]] {
        angles.copy_from_slice(start);
        if run.start(chain, &angles, target, settings).is_err() {
            return f64::INFINITY;
        }
        run.finish(chain, &mut angles, settings);
        let d = chain.tip(&angles).distance(target);
        if d < best {
            best = d;
            warm.copy_from_slice(&angles);
        }
        if best <= settings.threshold {
            break;
        }
    }
    best
}

/// The map: one best distance per cell, row by row from the top. `done` counts finished
/// rows, for a progress bar; `cancel` stops early (the rest stays infinite).
pub fn reach_map(
    chain: &Chain,
    grid: Grid,
    settings: &SolverSettings,
    done: &AtomicU32,
    cancel: &dyn Fn() -> bool,
) -> Vec<f64> {
    let rest = chain.rest_pose(settings.constraints);
    let mut warm = rest.clone();
    let mut run = Run::default();
    let mut out = vec![f64::INFINITY; (grid.cols * grid.rows) as usize];
    for row in 0..grid.rows {
        if cancel() {
            break;
        }
        for col in 0..grid.cols {
            out[(row * grid.cols + col) as usize] = best_distance(
                chain,
                grid.centre(col, row),
                settings,
                &mut run,
                &rest,
                &mut warm,
            );
        }
        done.fetch_add(1, Ordering::Relaxed);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn map_values_are_the_solvers_distances() {
        let chain = Chain::report_arm();
        let grid = Grid {
            min: Point::new(-3.0, -3.0),
            max: Point::new(4.0, 4.0),
            cols: 14,
            rows: 14,
        };
        let settings = map_settings(true);
        let done = AtomicU32::new(0);
        let map = reach_map(&chain, grid, &settings, &done, &|| false);
        assert_eq!(done.load(Ordering::Relaxed), 14);
        // Each value is a real pose's distance, no better than the target allows…
        for row in 0..14 {
            for col in 0..14 {
                let d = map[(row * 14 + col) as usize];
                let target = grid.centre(col, row);
                let bound = (target.distance(chain.base) - chain.reach()).max(0.0);
                assert!(
                    d.is_finite() && d >= bound - 1e-9,
                    "{col},{row}: {d} < {bound}"
                );
            }
        }
        // …and the solver from the rest pose alone does no better.
        let target = grid.centre(3, 5);
        let mut angles = chain.rest_pose(true);
        let mut run = Run::default();
        run.start(&chain, &angles, target, &settings).unwrap();
        run.finish(&chain, &mut angles, &settings);
        assert!(map[(5 * 14 + 3) as usize] <= chain.tip(&angles).distance(target) + 1e-12);
    }

    #[test]
    fn the_limits_make_the_bottom_right_hard() {
        let chain = Chain::report_arm();
        let settings = map_settings(true);
        let mut run = Run::default();
        let rest = vec![0.0, 0.0, 0.0, 0.0, 0.0];
        let mut warm = rest.clone();
        // The report's figure 3: low on the right, out of reach with the limits…
        let hard = Point::new(2.2, -1.6);
        let d = best_distance(&chain, hard, &settings, &mut run, &rest, &mut warm);
        assert_eq!(classify(d, settings.threshold), Reach::Far, "{d}");
        // …reached without them; and a point up on the left is reached with them.
        let free = map_settings(false);
        let mut warm = rest.clone();
        let d = best_distance(&chain, hard, &free, &mut run, &rest, &mut warm);
        assert_eq!(classify(d, free.threshold), Reach::Reached, "{d}");
        let mut warm = rest.clone();
        let d = best_distance(
            &chain,
            Point::new(-1.0, 1.5),
            &settings,
            &mut run,
            &rest,
            &mut warm,
        );
        assert_eq!(classify(d, settings.threshold), Reach::Reached);
    }
}
