//! `cargo bench --bench walk` (also `--profile dev`): creatures that walk by themselves over
//! a seeded hilly course, as the walking tests spawn them (`tests/plugin/harness/walker.rs`:
//! every leg straight at spawn, the game carrying each body along x, `IkRide` giving its
//! height and tilt).
//!
//! For a spider (eight legs), a centipede (twelve segments, 24 legs) and a biped (flat
//! feet), each at half, one and one and a half times the speed it is made for: 600 units
//! carried, then a second stopped, drawn at 60 frames a second over the 64 Hz tick, every
//! figure measured from the `GlobalTransform`s Bevy propagated (after the first second,
//! which the legs take to find the ground from straight, for the depth, the gait and the
//! body's height):
//! - sliding while planted (max), px;
//! - ground penetration of any foot (max), px;
//! - touch-downs, those off the ground, and steps a second;
//! - the share of frames with each body's gait minimum of feet planted (all but its largest
//!   gait group), and frames with two gait groups off the ground (violations);
//! - the body's height over the ground under it against its ride height (mean, max);
//! - a flat foot's worst angle to the ground.
//!
//! Then the cost: whole updates of 1, 10, 100 and 1,000 spiders walking (one fixed tick an
//! update) against the floor, the same world without the IK and the legs (a plain system
//! turning the joints), side by side; medians of 200.
//!
//! It ends with one line per creature and speed, and one for the cost.
//! `ARM_IK_WALK_SPIDERS=1,100` sets the cost rows' spider counts (empty: none);
//! `ARM_IK_WALK_CREATURES=spider,biped` the creatures walked (empty: none).

#[path = "../crates/bevy_ik2d/tests/plugin/harness/mod.rs"]
mod harness;
#[path = "common/updates.rs"]
mod updates;

use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use bevy_ik2d::prelude::*;

use harness::walker::{
    Carried, Carry, Course, Creature, Walked, biped, carry, centipede, spider, walk,
};
use updates::{side_by_side, turn_joints};

type Make = fn(&mut World, f32, f32) -> Creature;

/// The course every creature walks: seeded hills.
fn course() -> Course {
    Course::hills(7, (-600.0, 4000.0))
}

/// One walk's figures, and its summary line.
fn walk_row(make: Make, share: f32, course: &Course) -> String {
    let speed = make(&mut World::new(), 0.0, 0.0).speed * share;
    let go = 600.0 / speed;
    let (walked, creature) = walk(make, course, (60.0, speed), (go, go + 1.0));
    let Walked {
        frames,
        slide,
        penetration,
        touchdowns,
        off_ground,
        violations,
        gait_held,
        height_error,
        flat,
        ..
    } = walked;
    let mean_height = walked.mean_height_error(creature.bodies.len());
    println!(
        "  {:<10} {speed:>6.0} {slide:>10.4} {penetration:>10.4} {touchdowns:>6} {off_ground:>4} {:>8.2} {:>8.1} % {violations:>5} {mean_height:>7.2} {height_error:>7.2} {flat:>7.3}",
        creature.name,
        touchdowns as f32 / go,
        100.0 * gait_held as f32 / frames as f32,
    );
    format!(
        "walk {} {speed:.0} px/s: slide max {slide:.4} px, penetration max {penetration:.4} px, off-ground touch-downs {off_ground}, gait violations {violations}",
        creature.name
    )
}

/// An app of `spiders` spiders walking the course side by side, 60 apart, at the spider's
/// speed, with the IK or (`ik` false) the floor's plain system.
fn spiders_app(spiders: usize, ik: bool, course: &Course) -> App {
    let mut app = App::new();
    app.add_plugins((MinimalPlugins, TransformPlugin));
    if ik {
        app.add_plugins(IkPlugin::default());
        app.add_systems(FixedUpdate, carry.before(IkWalkSystems::Plan));
    } else {
        app.add_systems(FixedUpdate, (carry, turn_joints));
    }
    let step = app.world().resource::<Time<Fixed>>().timestep();
    app.insert_resource(TimeUpdateStrategy::ManualDuration(step));
    course.spawn(app.world_mut());
    let mut speed = 0.0;
    for i in 0..spiders {
        let x = -400.0 + 60.0 * (i % 40) as f32;
        let ground = course.height(x).expect("ground under every spider");
        speed = spider(app.world_mut(), x, ground).speed;
    }
    app.insert_resource(Carry {
        speed,
        stop: f32::INFINITY,
    });
    app
}

/// The cost rows, for each count of `spiders`; the line for 100 of them.
fn cost_rows(counts: &[usize], course: &Course) -> Option<String> {
    println!(
        "cost: whole updates of spiders walking, one fixed tick an update; medians of 200 after 2 s"
    );
    println!(
        "  {:>8} {:>10} {:>10} {:>11} {:>12} {:>8}",
        "spiders", "IK ms", "floor ms", "beyond ms", "µs a spider", "planted"
    );
    let mut hundred = None;
    for &n in counts {
        let (mut with, mut floor) = (spiders_app(n, true, course), spiders_app(n, false, course));
        let (ik, bare) = side_by_side(&mut with, &mut floor, 128);
        let mut steps = with.world_mut().query::<&IkStep>();
        let planted = steps
            .iter(with.world())
            .filter(|s| matches!(s, IkStep::Planted { .. }))
            .count();
        let legs = steps.iter(with.world()).count();
        let mut carried = with.world_mut().query_filtered::<(), With<Carried>>();
        assert_eq!(carried.iter(with.world()).count(), n);
        println!(
            "  {n:>8} {ik:>10.3} {bare:>10.3} {:>11.3} {:>12.1} {planted:>5}/{legs}",
            ik - bare,
            (ik - bare) * 1e3 / n as f64
        );
        if n == 100 {
            hundred = Some(format!(
                "walk cost: 100 spiders {:.3} ms a tick beyond the floor",
                ik - bare
            ));
        }
    }
    hundred
}

fn main() {
    // `cargo bench` passes `--bench`; a name after it would filter, which this bench does not.
    let counts: Vec<usize> = std::env::var("ARM_IK_WALK_SPIDERS")
        .map(|v| v.split(',').filter_map(|n| n.trim().parse().ok()).collect())
        .unwrap_or_else(|_| vec![1, 10, 100, 1000]);
    let course = course();
    println!(
        "walk: 600 units over seeded hills then 1 s stopped, drawn at 60 fps over the 64 Hz tick"
    );
    println!(
        "  {:<10} {:>6} {:>10} {:>10} {:>6} {:>4} {:>8} {:>10} {:>5} {:>7} {:>7} {:>7}",
        "creature",
        "u/s",
        "slide px",
        "depth px",
        "downs",
        "off",
        "steps/s",
        "gait min",
        "viol",
        "h mean",
        "h max",
        "flat °"
    );
    let mut summary = Vec::new();
    let creatures: Vec<(&str, Make)> = vec![
        ("spider", spider),
        ("centipede", centipede),
        ("biped", biped),
    ];
    let wanted = std::env::var("ARM_IK_WALK_CREATURES").ok();
    for (name, make) in creatures {
        if wanted
            .as_ref()
            .is_some_and(|w| !w.split(',').any(|n| n.trim() == name))
        {
            continue;
        }
        for share in [0.5, 1.0, 1.5] {
            summary.push(walk_row(make, share, &course));
        }
    }
    summary.extend(cost_rows(&counts, &course));
    println!();
    for line in summary {
        println!("{line}");
    }
}
