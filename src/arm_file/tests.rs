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
fn builtin_arm_is_the_librarys_report_arm() {
    let file = ArmFile::builtin().chain();
    let library = solver::Chain::report_arm();
    assert_eq!(file.base, library.base);
    assert_eq!(file.len(), library.len());
    for (a, b) in file.links.iter().zip(&library.links) {
        assert!((a.length - b.length).abs() < 1e-12, "{a:?} {b:?}");
        assert!((a.limits.min - b.limits.min).abs() < 1e-12, "{a:?} {b:?}");
        assert!((a.limits.max - b.limits.max).abs() < 1e-12, "{a:?} {b:?}");
    }
}

#[test]
fn syntax_error_names_line_and_column() {
    let err = ArmFile::parse("(\n  name: \"x\",\n  base: (0.5 -1.2),\n)", "bad.ron").unwrap_err();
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
                a.solver = Some(solver::SolverSettings {
                    step_fraction: 1.5,
                    ..solver::SolverSettings::default()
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
    arm.solver = Some(solver::SolverSettings {
        method: solver::Method::Dls,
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

#[test]
fn file_angles_count_clockwise_and_the_crate_counter_clockwise() {
    // The report's upper arm may turn 100° counter-clockwise and 80° clockwise: in the
    // crate's convention that is [-80°, 100°].
    let limits = limits_from_file(-100.0, 80.0);
    assert!(
        (limits.min - (-80f64).to_radians()).abs() < 1e-12,
        "{limits:?}"
    );
    assert!(
        (limits.max - 100f64.to_radians()).abs() < 1e-12,
        "{limits:?}"
    );
    assert_eq!(limits_to_file(limits), (-100.0, 80.0));
    // A clockwise file angle turns the link towards +x, as the report draws it.
    let chain = solver::Chain {
        base: solver::Point::ZERO,
        links: vec![solver::Link {
            length: 1.0,
            limits: solver::Limits::FREE,
        }],
    };
    let tip = chain.tip(&[angle_from_file(90.0)]);
    assert!(
        (tip.x - 1.0).abs() < 1e-12 && tip.y.abs() < 1e-12,
        "{tip:?}"
    );
    assert_eq!(angle_to_file(0.0).to_string(), "0");
    assert_eq!(angle_to_file(angle_from_file(-12.5)), -12.5);
}
