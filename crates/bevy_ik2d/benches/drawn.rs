//! `cargo bench -p bevy_ik2d --bench drawn`: how far the drawn end effector is from its target, frame by
//! frame, as a game moves things.
//!
//! Each case is `MinimalPlugins` + `TransformPlugin` + `IkPlugin` through the prelude, with
//! frames of 1/30, 1/60 and 1/144 s over the default 64 Hz fixed clock. After each frame the
//! end effector is read from its `GlobalTransform` (what a renderer draws) and measured
//! against its target as it stands in that frame. Lengths are pixels (world units); the
//! chains' threshold is the default 0.001. The first half second (the arm's first arrival)
//! is left out; the next three seconds are measured.
//!
//! - **cursor**: a hand following a ball moved in `Update` round a circle at 120 px/s;
//! - **fixed**: the same ball moved in `FixedUpdate`, before `IkSystems::Prepare`;
//! - **fixed after**: the same ball moved in `FixedUpdate`, after `IkSystems::Solve`;
//! - **walking**: a body walking at 90 px/s in `Update`, its foot planted on a point of the
//!   ground and planted again a stride ahead when it falls behind;
//! - **sword**: an off hand on the grip of a sword that the main hand (following the
//!   cursor ball) holds as its child;
//! - **update**: the cursor case with the plugin in `Update`.
//!
//! Then the cost: 10,000 such arms after their own balls at 60 fps over 64 Hz, the
//! plugin's time a frame in its tick (`IkSystems::Prepare` and `Solve`, in the frames
//! that had one) and in the frame (`IkSystems::Frame` and `Display`), medians over 120
//! frames; and the same crowd with every ball still (sleeping).
//!
//! "Reached but off": frames whose `IkStatus` said `Reached` while the drawn end effector was
//! more than 0.05 px beyond the threshold from its target.

use bevy::prelude::*;

#[path = "../tests/plugin/harness/mod.rs"]
mod harness;

use harness::frames::{
    self, Case, FRAME_RATES, MEASURED_S, THRESHOLD, WARM_UP_S, app_for, measure,
};

fn main() {
    println!(
        "drawn-frame benchmark: the drawn end effector (its GlobalTransform) against its target in the same frame, over a {} Hz fixed clock, {MEASURED_S} s a case after {WARM_UP_S} s",
        Time::<Fixed>::default().timestep().as_secs_f64().recip()
    );
    println!(
        "  {:<11} {:>5} {:>7} {:>9} {:>9} {:>9} {:>16} {:>13} {:>22}",
        "case",
        "fps",
        "frames",
        "worst px",
        "mean px",
        "p95 px",
        "reached but off",
        "speed-held",
        "worst px not held"
    );
    for case in Case::ALL {
        for fps in FRAME_RATES {
            let mut app = app_for(case, fps);
            let warm = (WARM_UP_S * fps).round() as usize;
            let frames = (MEASURED_S * fps).round() as usize;
            for _ in 0..warm {
                app.update();
            }
            let mut errors = Vec::with_capacity(frames);
            let mut reached_off = 0;
            let (mut limited, mut free_worst) = (0, 0.0f32);
            for _ in 0..frames {
                app.update();
                let frame = measure(&app);
                if frame.reached && frame.error > THRESHOLD + 0.05 {
                    reached_off += 1;
                }
                if frame.speed_limited {
                    limited += 1;
                } else {
                    free_worst = free_worst.max(frame.error);
                }
                errors.push(frame.error);
            }
            errors.sort_by(f32::total_cmp);
            let worst = errors.last().copied().unwrap_or(0.0);
            let mean = errors.iter().sum::<f32>() / errors.len().max(1) as f32;
            let p95 = errors[(errors.len() * 95 / 100).min(errors.len() - 1)];
            println!(
                "  {:<11} {:>5} {:>7} {:>9.3} {:>9.3} {:>9.3} {:>16} {:>13} {:>22.4}",
                case.name(),
                fps,
                frames,
                worst,
                mean,
                p95,
                reached_off,
                limited,
                free_worst
            );
        }
    }
    println!();
    frames::print_frame_costs(&[10_000]);
}
