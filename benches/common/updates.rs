//! What the benches that time whole `app.update()`s share: the timed updates, side by side
//! with a floor (the same world without the IK), their medians, and the floor's stand-in for
//! the IK.

use std::time::Instant;

use bevy::prelude::*;
use bevy_ik2d::prelude::*;

/// The floor's stand-in for the IK: every joint turned a little each tick.
pub fn turn_joints(time: Res<Time>, mut joints: Query<&mut Transform, With<IkJoint>>) {
    let a = 0.1 * (time.elapsed_secs()).sin();
    for mut transform in &mut joints {
        transform.rotation = Quat::from_rotation_z(a);
    }
}

/// The median of `v` (NaN for none).
pub fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// `updates` timed updates, ms each.
pub fn timed(app: &mut App, updates: usize) -> Vec<f64> {
    (0..updates)
        .map(|_| {
            let start = Instant::now();
            app.update();
            start.elapsed().as_secs_f64() * 1e3
        })
        .collect()
}

/// The median update of `with` and of `floor`, ms, side by side: after `settle` updates
/// each, 200 updates each, the two alternating in blocks of 50.
pub fn side_by_side(with: &mut App, floor: &mut App, settle: usize) -> (f64, f64) {
    timed(with, settle);
    timed(floor, settle);
    let (mut ik, mut bare) = (Vec::new(), Vec::new());
    for _ in 0..4 {
        ik.extend(timed(with, 50));
        bare.extend(timed(floor, 50));
    }
    (median(ik), median(bare))
}
