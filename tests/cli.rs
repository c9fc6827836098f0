//! The command line: JSON contract, determinism across thread counts, bad input.

use std::process::Command;

fn calibrate(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_calibrate"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn json_without_wall(out: &std::process::Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    v.as_object_mut()
        .unwrap()
        .remove("wall_s")
        .expect("wall_s present");
    v
}

#[test]
fn simulate_json_has_the_contract_keys() {
    let out = calibrate(&["simulate", "brazilian", "--grain-size", "6", "--json"]);
    let v = json_without_wall(&out);
    assert_eq!(v["test"], "brazilian");
    assert!(v["properties"]["Ti_MPa"].as_f64().unwrap() > 0.0);
    for key in [
        "grains",
        "contacts",
        "steps",
        "tensile_cracks",
        "shear_cracks",
    ] {
        assert!(v["counts"][key].as_u64().is_some(), "counts.{key}");
    }
}

#[test]
fn same_seed_same_json_on_one_and_two_threads() {
    let run = |seed: &str, threads: &str| {
        let common = [
            "simulate",
            "envelope",
            "--sigma3",
            "0,10",
            "--grain-size",
            "6",
        ];
        let args: Vec<&str> = common
            .iter()
            .copied()
            .chain(["--seed", seed, "--threads", threads, "--json"])
            .collect();
        json_without_wall(&calibrate(&args))
    };
    let one = run("7", "1");
    assert_eq!(one, run("7", "2"));
    assert_ne!(one, run("8", "2"), "another seed gives another specimen");
    // The flow solves and the three hydrostatic tests side by side, too.
    for test in ["permeability", "poroelastic"] {
        let args = |threads| {
            [
                "simulate",
                test,
                "--grain-size",
                "6",
                "--threads",
                threads,
                "--json",
            ]
        };
        assert_eq!(
            json_without_wall(&calibrate(&args("1"))),
            json_without_wall(&calibrate(&args("2"))),
            "{test}"
        );
    }
}

fn assert_bad_input(out: &std::process::Output, needle: &str) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains(needle), "message names `{needle}`: {err}");
    assert!(out.stdout.is_empty());
}

#[test]
fn bad_input_exits_2_naming_the_field() {
    let dir = std::env::temp_dir().join(format!("gbm-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let write = |name: &str, text: &str| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p.to_str().unwrap().to_string()
    };
    let files = [
        (
            "malformed.json",
            r#"{"contact": {"tensile_mpa": "ten"}}"#,
            "contact.tensile_mpa",
        ),
        (
            "unknown.json",
            r#"{"contact": {"tensile_mpq": 10}}"#,
            "tensile_mpq",
        ),
        (
            "impossible.json",
            r#"{"contact": {"phi_c_deg": 95}}"#,
            "contact.phi_c_deg",
        ),
        (
            "negative.json",
            r#"{"types": {"quartz-biotite": {"stiffness_n": -2}}}"#,
            "types.quartz-biotite.stiffness_n",
        ),
        (
            "unknown-type.json",
            r#"{"types": {"quartz-mica": {}}}"#,
            "types.quartz-mica",
        ),
        ("broken.json", r#"{"contact": "#, "broken.json"),
    ];
    for (name, text, field) in files {
        let path = write(name, text);
        assert_bad_input(&calibrate(&["simulate", "ucs", "--params", &path]), field);
    }
    assert_bad_input(&calibrate(&["simulate", "triaxial"]), "triaxial");
    assert_bad_input(
        &calibrate(&["simulate", "ucs", "--grain-size=-3"]),
        "--grain-size",
    );
    assert_bad_input(
        &calibrate(&["simulate", "ucs", "--params", "/nonexistent/p.json"]),
        "/nonexistent/p.json",
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn out_writes_curves_vtk_and_pictures() {
    let dir = std::env::temp_dir().join(format!("gbm-out-{}", std::process::id()));
    let out = calibrate(&[
        "simulate",
        "cscbd-ii",
        "--grain-size",
        "6",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(out.status.success());
    for f in [
        "cscbd-ii-curve.csv",
        "cscbd-ii-cracks.csv",
        "cscbd-ii-final.vtu",
        "cscbd-ii-cracks.svg",
        "cscbd-ii-stress-strain.svg",
    ] {
        let text = std::fs::read_to_string(dir.join(f)).unwrap_or_else(|_| panic!("{f} written"));
        assert!(text.len() > 100, "{f} has content");
    }
    let vtu = std::fs::read_to_string(dir.join("cscbd-ii-final.vtu")).unwrap();
    assert!(vtu.contains("Name=\"crack_mode\"") && vtu.contains("Name=\"sigma_yy_MPa\""));
    std::fs::remove_dir_all(&dir).ok();
}

/// The example params file in targets/ is exactly the built-in default.
#[test]
fn shipped_default_params_match_the_built_in_ones() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/targets/default-params.json");
    let p =
        gbm_calibrate::model::params::MicroParams::from_file(std::path::Path::new(path)).unwrap();
    assert_eq!(p, gbm_calibrate::model::params::MicroParams::default());
}

/// A binary built without MPI refuses to run as one of several ranks: each would run the
/// whole command into the same run directory.
#[cfg(not(feature = "mpi"))]
#[test]
fn a_binary_without_mpi_refuses_to_run_under_mpirun() {
    let out = Command::new(env!("CARGO_BIN_EXE_calibrate"))
        .args(["evaluate", "--targets", "targets/ldb.json"])
        .env("OMPI_COMM_WORLD_SIZE", "3")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--features mpi"));
}
