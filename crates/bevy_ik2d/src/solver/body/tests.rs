use super::*;
use crate::solver::SplitMix64;
use crate::solver::figure::{self, Figure, HAND};
use crate::solver::{Point, RunStatus, wrap_angle};

fn solve(figure: &Figure, goals: &[BodyGoal], from: &[f64]) -> (BodyRun, Vec<f64>, RunStatus) {
    let mut values = from.to_vec();
    let mut run = BodyRun::default();
    run.start(&figure.body, goals, &values).unwrap();
    let status = run.finish(&figure.body, goals, &mut values, &BodySettings::default());
    (run, values, status)
}

fn within_limits(body: &Body, values: &[f64]) -> bool {
    body.joints
        .iter()
        .zip(values)
        .all(|(j, &v)| j.limits.contains(v))
}

#[test]
fn columns_match_finite_differences() {
    let figure = figure::figure();
    let mut rng = SplitMix64::new(3);
    let values = figure.random_pose(&mut rng);
    let goals = figure.goals_of(&figure.random_pose(&mut rng), 1, 0.01);
    let mut run = BodyRun::default();
    run.start(&figure.body, &goals, &values).unwrap();
    figure.body.frames(&values, &mut run.frames);
    let n = values.len();
    for (k, goal) in goals.iter().enumerate() {
        run.order = vec![k];
        let m = run.rows(&figure.body, &goals, 0, 1);
        assert_eq!(m, 2);
        for j in 0..n {
            let h = 1e-6;
            let mut up = values.clone();
            up[j] += h;
            let mut down = values.clone();
            down[j] -= h;
            let moved = (figure.body.point(&up, goal.joint, goal.point)
                - figure.body.point(&down, goal.joint, goal.point))
                * (0.5 / h);
            // The goal's chain alone turns for it: other columns are 0.
            let own = {
                let mut at = Some(goal.joint);
                let mut left = goal.joints;
                let mut found = false;
                while let Some(a) = at
                    && left > 0
                {
                    found |= a == j;
                    at = figure.body.joints[a].parent;
                    left -= 1;
                }
                found
            };
            let expected = if own { moved } else { Point::ZERO };
            assert!(
                (run.jq[j] - expected.x).abs() < 1e-5,
                "goal {k} joint {j} x"
            );
            assert!(
                (run.jq[n + j] - expected.y).abs() < 1e-5,
                "goal {k} joint {j} y"
            );
        }
    }
}

#[test]
fn two_hands_on_a_shared_spine_meet_attainable_pairs() {
    let figure = figure::torso();
    let mut rng = SplitMix64::new(70);
    let mut met = 0;
    for _ in 0..200 {
        let pose = figure.random_pose(&mut rng);
        let goals = figure.goals_of(&pose, 0, 0.01);
        let (run, values, status) = solve(&figure, &goals, &figure.rest_pose());
        assert!(within_limits(&figure.body, &values));
        if status == RunStatus::Reached {
            met += 1;
            assert!(run.outcomes().iter().all(|o| o.met && o.distance <= 0.01));
        }
    }
    assert!(met >= 198, "{met} of 200 pairs met");
}

#[test]
fn a_lower_goal_never_moves_a_higher_ones_effector() {
    // The left hand at level 0 on a point it reaches; the right hand at level 1 wants a point
    // beyond what the spine can give it with the left hand held.
    let figure = figure::torso();
    let mut rng = SplitMix64::new(5);
    let mut held = 0;
    for case in 0..100 {
        let pose = figure.random_pose(&mut rng);
        let mut goals = figure.goals_of(&pose, 1, 0.01);
        goals[0].level = 0;
        let far = figure.random_pose(&mut rng);
        let reach =
            figure.hands_at(&far)[1] + Point::new(rng.range(-40.0, 40.0), rng.range(-40.0, 40.0));
        goals[1].target = GoalTarget::Fixed(reach);
        let (run, values, _) = solve(&figure, &goals, &figure.rest_pose());
        let left = run.outcomes()[0];
        assert!(
            left.met,
            "case {case}: the higher goal is left {} away",
            left.distance
        );
        let hand = figure.hands_at(&values)[0];
        assert!(hand.distance(pose_target(&goals[0])) <= 0.01);
        let right = run.outcomes()[1];
        if !right.met && right.held_by == Some(0) {
            held += 1;
        }
        if !right.met {
            assert!(right.held_by.is_none() || right.held_by == Some(0));
        }
    }
    assert!(held > 0, "no case where the left hand held the right");
}

fn pose_target(goal: &BodyGoal) -> Point {
    match goal.target {
        GoalTarget::Fixed(p) => p,
        GoalTarget::On { .. } => unreachable!(),
    }
}

#[test]
fn conflicting_goals_of_one_level_share_the_miss_by_weight() {
    // Both hands of the torso to points far apart on either side: neither can reach.
    let figure = figure::torso();
    let mut goals = figure.goals_of(&figure.rest_pose(), 0, 0.01);
    goals[0].target = GoalTarget::Fixed(Point::new(-300.0, 40.0));
    goals[1].target = GoalTarget::Fixed(Point::new(300.0, 40.0));
    goals[1].weight = 20.0;
    let (run, _, status) = solve(&figure, &goals, &figure.rest_pose());
    assert!(matches!(status, RunStatus::BestEffort(_)));
    let [a, b] = [run.outcomes()[0], run.outcomes()[1]];
    assert!(
        b.distance < a.distance - 5.0,
        "{} vs {}",
        a.distance,
        b.distance
    );
    goals[1].weight = 1.0;
    goals[0].weight = 20.0;
    let (run, _, _) = solve(&figure, &goals, &figure.rest_pose());
    let [a, b] = [run.outcomes()[0], run.outcomes()[1]];
    assert!(
        a.distance < b.distance - 5.0,
        "{} vs {}",
        a.distance,
        b.distance
    );
    assert!(a.held_by.is_none() && b.held_by.is_none());
}

#[test]
fn the_slider_lowers_the_hips_for_a_hand_and_the_feet_stay() {
    let figure = figure::figure();
    let rest = figure.rest_pose();
    let mut goals = figure.goals_of(&rest, 1, 0.01);
    // The right hand low beside the right leg: only lower hips get it there.
    goals.remove(2);
    goals[2].target = GoalTarget::Fixed(Point::new(25.0, 50.0));
    let (run, values, status) = solve(&figure, &goals, &rest);
    assert_eq!(status, RunStatus::Reached, "{:?}", run.outcomes());
    assert!(values[0] < -5.0, "the pelvis slid {}", values[0]);
    assert!(within_limits(&figure.body, &values));
    for (foot, start) in figure.feet_at(&values).iter().zip(figure.feet_at(&rest)) {
        assert!(foot.distance(start) <= 0.01);
    }
}

#[test]
fn a_stiff_spine_leans_only_when_the_arm_cannot_reach() {
    // The posture let settle: what a game's later ticks give a body that keeps its goals.
    let settings = BodySettings {
        settle_iterations: 200,
        max_iterations: 400,
        ..BodySettings::default()
    };
    let figure = figure::torso();
    let rest = figure.rest_pose();
    let mut goals = figure.goals_of(&rest, 0, 0.01);
    goals.remove(0);
    let lean = |goals: &[BodyGoal]| {
        let mut values = rest.clone();
        let mut run = BodyRun::default();
        run.start(&figure.body, goals, &values).unwrap();
        let status = run.finish(&figure.body, goals, &mut values, &settings);
        assert_eq!(status, RunStatus::Reached);
        values[0].abs() + values[1].abs()
    };
    // Within the arm's own reach: the spine stands straight.
    goals[0].target = GoalTarget::Fixed(Point::new(30.0, 40.0));
    let near = lean(&goals);
    assert!(
        near < 0.01,
        "the spine leans {near} rad for a point the arm reaches"
    );
    // Beyond it: the spine leans.
    goals[0].target = GoalTarget::Fixed(Point::new(75.0, 70.0));
    let far = lean(&goals);
    assert!(far > 0.1, "the spine leans {far} rad");
}

#[test]
fn an_off_hand_reaches_a_point_the_main_hand_holds() {
    let figure = figure::torso();
    let rest = figure.rest_pose();
    let mut goals = figure.goals_of(&rest, 0, 0.01);
    goals[0].target = GoalTarget::Fixed(Point::new(25.0, 30.0));
    // The grip 15 units along the main hand's frame past its effector.
    goals[1].target = GoalTarget::On {
        joint: figure.hands[0],
        point: Point::new(0.0, HAND + 15.0),
    };
    goals[1].level = 1;
    let (run, values, status) = solve(&figure, &goals, &rest);
    assert_eq!(status, RunStatus::Reached, "{:?}", run.outcomes());
    let grip = figure
        .body
        .point(&values, figure.hands[0], Point::new(0.0, HAND + 15.0));
    assert!(figure.hands_at(&values)[1].distance(grip) <= 0.01);
}

#[test]
fn an_aim_turns_the_hand() {
    let figure = figure::torso();
    let rest = figure.rest_pose();
    let mut goals = figure.goals_of(&rest, 0, 0.01);
    goals.truncate(1);
    goals[0].target = GoalTarget::Fixed(Point::new(-30.0, 50.0));
    goals[0].aim = Some(1.2);
    let (run, values, status) = solve(&figure, &goals, &rest);
    assert_eq!(status, RunStatus::Reached, "{:?}", run.outcomes());
    let heading = figure.body.heading(&values, figure.hands[0]);
    assert!(wrap_angle(heading - 1.2).abs() <= 1e-3);
}

#[test]
fn bad_goals_and_joints_are_refused() {
    let figure = figure::torso();
    let rest = figure.rest_pose();
    let mut goals = figure.goals_of(&rest, 0, 0.01);
    goals[1].target = GoalTarget::Fixed(Point::new(f64::NAN, 0.0));
    let mut run = BodyRun::default();
    assert_eq!(
        run.start(&figure.body, &goals, &rest),
        Err(BodyError::BadGoal(1))
    );
    goals[1].target = GoalTarget::Fixed(Point::ZERO);
    goals[0].joint = 99;
    assert_eq!(
        run.start(&figure.body, &goals, &rest),
        Err(BodyError::NoSuchJoint(0))
    );
    let mut body = figure.body.clone();
    body.joints[0].parent = Some(3);
    assert_eq!(run.start(&body, &[], &rest), Err(BodyError::Order(0)));
}

#[test]
fn the_same_body_gives_the_same_bits() {
    let figure = figure::figure();
    let mut rng = SplitMix64::new(9);
    let goals = figure.goals_of(&figure.random_pose(&mut rng), 1, 0.01);
    let (_, a, _) = solve(&figure, &goals, &figure.rest_pose());
    let (_, b, _) = solve(&figure, &goals, &figure.rest_pose());
    assert_eq!(
        a.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
        b.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
    );
}

#[test]
fn once_met_a_higher_goal_stays_met_at_every_iteration() {
    // Restarts off: every pose the run passes through, not only its best.
    let settings = BodySettings {
        restarts: 0,
        ..BodySettings::default()
    };
    let figure = figure::figure();
    let mut rng = SplitMix64::new(11);
    let mut checked = 0;
    for case in 0..100 {
        let pose = figure.random_pose(&mut rng);
        let mut goals = figure.goals_of(&pose, 1, 0.01);
        // Hands to anywhere near: often out of what the planted feet allow.
        for g in &mut goals[2..] {
            g.target =
                GoalTarget::Fixed(Point::new(rng.range(-120.0, 120.0), rng.range(0.0, 200.0)));
        }
        let mut values = figure.rest_pose();
        let mut run = BodyRun::default();
        run.start(&figure.body, &goals, &values).unwrap();
        let mut met_at = None;
        loop {
            let status = run.iterate(&figure.body, &goals, &mut values, &settings);
            let feet_met = run.outcomes()[..2].iter().all(|o| o.met);
            if met_at.is_some() {
                checked += 1;
                assert!(
                    feet_met,
                    "case {case}: a foot left its target at iteration {}",
                    run.iterations()
                );
            } else if feet_met {
                met_at = Some(run.iterations());
            }
            if status.is_finished() {
                break;
            }
        }
        assert!(within_limits(&figure.body, &values));
    }
    assert!(checked > 500, "{checked} iterations checked");
}

/// Runs `goals` from `from` with no restarts, as a tracking tick runs them.
fn solve_without_restarts(
    figure: &Figure,
    goals: &[BodyGoal],
    from: &[f64],
) -> (Vec<f64>, RunStatus) {
    let mut values = from.to_vec();
    let mut run = BodyRun::default();
    run.start(&figure.body, goals, &values).unwrap();
    let settings = BodySettings {
        restarts: 0,
        ..BodySettings::default()
    };
    let status = run.finish(&figure.body, goals, &mut values, &settings);
    (values, status)
}

#[test]
fn straight_limbs_on_their_limits_bend_to_goals_inside_their_reach_without_restarts() {
    let figure = figure::figure();
    let straight = figure.rest_pose();
    let [left, _] = figure.hands;
    let (left_elbow, [left_knee, _]) = (left - 1, figure.feet.unwrap());
    assert_eq!(straight[left_elbow], 0.0, "the elbow rests on its limit");
    assert_eq!(straight[left_knee], 0.0, "so does the knee");
    let mut rng = SplitMix64::new(11);
    let mut met = 0;
    let sets = 60;
    for _ in 0..sets {
        let pose = figure.random_pose(&mut rng);
        let goals = figure.goals_of(&pose, 1, 0.01);
        let (values, status) = solve_without_restarts(&figure, &goals, &straight);
        assert!(within_limits(&figure.body, &values));
        if status == RunStatus::Reached {
            met += 1;
        }
    }
    // The same sets from the straight pose without the way out stall where they stand
    // (about half of them): the way out meets nearly all, with no restart.
    assert!(
        met >= sets * 9 / 10,
        "{met} of {sets} met from straight limbs"
    );
}

#[test]
fn a_straight_elbow_bends_to_the_side_its_limits_open_most() {
    // The arm alone (its shoulder, elbow and wrist), the elbow free a little the wrong way.
    let mut figure = figure::torso();
    let [hand, _] = figure.hands;
    let elbow = hand - 1;
    figure.body.joints[elbow].limits = crate::solver::Limits {
        min: -0.2,
        max: 2.5,
    };
    let mut pose = figure.rest_pose();
    pose[elbow] = 1.2;
    pose[elbow - 1] = 0.4;
    let target = figure.hands_at(&pose)[0];
    let goal = BodyGoal {
        joints: 3,
        ..BodyGoal::new(hand, Point::new(0.0, HAND), GoalTarget::Fixed(target), 0.01)
    };
    let (values, status) = solve_without_restarts(&figure, &[goal], &figure.rest_pose());
    assert_eq!(status, RunStatus::Reached, "{values:?}");
    assert!(
        values[elbow] > 0.3,
        "the elbow bent its open way: {}",
        values[elbow]
    );
}

#[test]
fn the_sparse_cholesky_solve_gives_the_dense_ones_bits() {
    use super::priority::{cholesky, cholesky_solve};
    // Every term of both sums, as the solve was before it kept to the spans not zero.
    fn dense(l: &[f64], m: usize, b: &mut [f64]) {
        let divide = |s: f64, d: f64| if d > 0.0 { s / d } else { 0.0 };
        for i in 0..m {
            let mut s = b[i];
            for k in 0..i {
                s -= l[i * m + k] * b[k];
            }
            b[i] = divide(s, l[i * m + i]);
        }
        for i in (0..m).rev() {
            let mut s = b[i];
            for k in (i + 1)..m {
                s -= l[k * m + i] * b[k];
            }
            b[i] = divide(s, l[i * m + i]);
        }
    }
    let mut rng = SplitMix64::new(11);
    for (m, block) in [(6, 6), (16, 2), (12, 3), (9, 1)] {
        // G = A Aᵀ of rows that touch only their block's columns (or every column).
        let n = m;
        let a: Vec<f64> = (0..m * n)
            .map(|i| {
                let (r, c) = (i / n, i % n);
                if r / block == c / block {
                    rng.next_f64() - 0.5
                } else {
                    0.0
                }
            })
            .collect();
        let mut g = vec![0.0; m * m];
        for r in 0..m {
            for s in 0..m {
                g[r * m + s] = (0..n).map(|j| a[r * n + j] * a[s * n + j]).sum();
            }
        }
        cholesky(&mut g, m, 1e-9);
        for j in 0..n {
            let mut sparse: Vec<f64> = (0..m).map(|r| a[r * n + j]).collect();
            let mut every = sparse.clone();
            cholesky_solve(&g, m, &mut sparse);
            dense(&g, m, &mut every);
            for (s, e) in sparse.iter().zip(&every) {
                assert!(
                    s == e || (s.abs() == 0.0 && e.abs() == 0.0),
                    "{m}/{block}: {s} and {e}"
                );
            }
        }
    }
}
