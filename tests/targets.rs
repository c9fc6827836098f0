//! The targets file: the shipped LdB files are valid; malformed files are refused before any
//! simulation runs, with exit status 2 and the field named.

use std::process::Command;

fn evaluate(path: &str) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_calibrate"))
        .args(["evaluate", "--targets", path, "--json"])
        .output()
        .expect("the binary runs")
}

#[test]
fn shipped_targets_are_valid() {
    let load = |name: &str| {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("targets")
            .join(name);
        gbm_calibrate::targets::Targets::from_file(&path).unwrap()
    };
    let t = load("ldb.json");
    assert!(t.targets.len() >= 15 && t.parameters.len() >= 7);
    assert!(t.targets.iter().all(|x| !x.source.is_empty()));
    let elastic = load("ldb-elastic-closure.json");
    assert!(elastic
        .parameters
        .iter()
        .any(|p| p.name.to_string() == "physics.crack_closure" && p.free));
}

#[test]
fn malformed_targets_exit_2_naming_the_field() {
    let good =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/targets/ldb.json")).unwrap();
    let dir = std::env::temp_dir().join(format!("gbm-targets-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cases = [
        (
            "missing field",
            good.replacen("\"material\"", "\"materiel\"", 1),
            "materiel",
        ),
        (
            "wrong type",
            good.replacen("\"value\": 69.0", "\"value\": \"69\"", 1),
            "targets[0].value",
        ),
        (
            "unknown field",
            good.replacen("\"tol\": 6.9,", "\"tol\": 6.9, \"tolerance\": 1,", 1),
            "tolerance",
        ),
        (
            "negative tolerance",
            good.replacen("\"tol\": 6.9", "\"tol\": -6.9", 1),
            "targets[0].tol",
        ),
        (
            "bounds inverted",
            good.replacen("[0.5, 0.95]", "[0.95, 0.5]", 1),
            "bounds",
        ),
        (
            "parameter bounds inverted",
            good.replacen("[0.3, 30.0]", "[30.0, 0.3]", 1),
            "parameters[0].bounds",
        ),
        (
            "unknown test",
            good.replacen("\"brazilian\": {}", "\"brasilian\": {}", 1),
            "tests.brasilian",
        ),
        (
            "wrong unit",
            good.replacen("\"unit\": \"GPa\"", "\"unit\": \"MPa\"", 1),
            "targets[0].unit",
        ),
        (
            "unknown parameter",
            good.replacen("contact.ks_kn", "contact.kskn", 1),
            "parameters[1].name",
        ),
        (
            "impossible bound",
            good.replacen("[36.0, 70.0]", "[36.0, 95.0]", 1),
            "parameters[4].bounds",
        ),
        (
            "unknown contact type",
            good.replacen("contact.ks_kn", "types.quartz-granite.ks_kn", 1),
            "parameters[1].name",
        ),
        (
            "unknown field of a contact type",
            good.replacen("contact.ks_kn", "types.quartz-biotite.ks", 1),
            "parameters[1].name",
        ),
        (
            "impossible bound of a contact type",
            good.replacen("contact.phi_c_deg", "types.biotite-biotite.phi_c_deg", 1)
                .replacen("[36.0, 70.0]", "[36.0, 95.0]", 1),
            "parameters[4].bounds",
        ),
        (
            "a disc's size for a rectangle",
            good.replacen("\"ucs\": {}", "\"ucs\": { \"diameter_mm\": 54 }", 1),
            "tests.ucs.diameter_mm",
        ),
        (
            "a specimen a few grains across",
            good.replacen(
                "\"brazilian\": {}",
                "\"brazilian\": { \"diameter_mm\": 12 }",
                1,
            ),
            "tests.brazilian.diameter_mm",
        ),
        (
            "a property the test does not report",
            good.replacen("peak_MPa_at_sigma3_10", "peak_MPa_at_sigma3_15", 1),
            "targets[8].property",
        ),
        (
            "a ratio over a property the test does not report",
            good.replacen("\"over\": \"UCS_MPa\"", "\"over\": \"UCS\"", 1),
            "targets[3].over",
        ),
        (
            "a parameter twice",
            good.replacen("contact.ks_kn", "contact.stiffness_n", 1),
            "parameters[1].name",
        ),
        (
            "a target's name twice",
            good.replacen("\"name\": \"nu\"", "\"name\": \"E\"", 1),
            "targets[1].name",
        ),
        (
            "an unknown basis",
            good.replacen(
                "\"unit\": \"GPa\"",
                "\"basis\": \"2d\", \"unit\": \"GPa\"",
                1,
            ),
            "targets[0].basis",
        ),
    ];
    for (what, text, field) in cases {
        assert_ne!(text, good, "{what}: the case changes the file");
        let path = dir.join("bad.json");
        std::fs::write(&path, text).unwrap();
        let start = std::time::Instant::now();
        let out = evaluate(path.to_str().unwrap());
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{what}: {err}");
        assert!(
            err.contains(field),
            "{what}: message names `{field}`: {err}"
        );
        assert!(
            start.elapsed().as_secs_f64() < 2.0,
            "{what}: refused before any simulation"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}
