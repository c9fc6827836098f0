//! The calibrator on a synthetic targets file made by the model itself: it recovers the known
//! parameters, and a run killed with SIGKILL mid-evaluation and resumed ends exactly as an
//! uninterrupted one.

use std::path::{Path, PathBuf};
use std::process::Command;

const SYNTHETIC: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/synthetic-ucs.json");

fn calibrate(cwd: &Path, args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_calibrate"));
    c.current_dir(cwd).args(args);
    c
}

/// Runs the calibrator and insists on success.
fn calibrate_ok(cwd: &Path, args: &[&str]) {
    let out = calibrate(cwd, args).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gbm-calib-{name}-{}", std::process::id()));
    std::fs::remove_dir_all(&d).ok();
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn best(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("best.json")).expect("best.json written");
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let o = v.as_object_mut().unwrap();
    // What legitimately differs between an interrupted and an uninterrupted run.
    o.remove("wall_s");
    o.remove("pace_s");
    o.remove("simulations_run");
    v
}

#[test]
fn synthetic_targets_recover_the_known_parameters() {
    let cwd = scratch("recover");
    calibrate_ok(
        &cwd,
        &[
            "--targets",
            SYNTHETIC,
            "--run",
            "r",
            "--max-evals",
            "24",
            "--quiet",
        ],
    );
    let b = best(&cwd.join("runs/r"));
    let params = b["params"].as_array().unwrap();
    let value = |name: &str| {
        params
            .iter()
            .find(|p| p[0] == name)
            .map(|p| p[1].as_f64().unwrap())
            .unwrap()
    };
    for (name, truth) in [("contact.stiffness_n", 8.0), ("contact.tensile_mpa", 12.0)] {
        let v = value(name);
        assert!(
            (v / truth - 1.0).abs() < 0.10,
            "{name}: {v} vs truth {truth}"
        );
    }
    assert!(b["misfit"].as_f64().unwrap() < 0.5);
    // Whether the search had levelled off is judged on its final stage's history and on the
    // step its sensitivities predict (never above the misfit where it starts), and said.
    let c = &b["convergence"];
    assert_eq!(c["tail"]["stage"], "polish", "{c}");
    assert!(c["predicted"].as_f64().unwrap() <= c["at_minimum"].as_f64().unwrap() + 1e-9);
    assert!(c["still_falling"].is_boolean());
    assert!(b["targets"]
        .as_array()
        .unwrap()
        .iter()
        .all(|t| t["within"] == true));
    let report = std::fs::read_to_string(cwd.join("runs/r/report.md")).unwrap();
    for section in [
        "contact.tensile_mpa",
        "The search ",
        "Contact laws per contact type",
        "Seed-to-seed spread",
        "Identifiability",
    ] {
        assert!(report.contains(section), "report lacks {section}");
    }
    // Both parameters act on the targets: the data must pin them down.
    let std_unit = b["sensitivity"]["std_unit"].as_array().unwrap();
    assert!(
        std_unit.iter().all(|e| e.as_f64().unwrap() < 0.1),
        "{std_unit:?}"
    );
    assert_eq!(b["spread"].as_array().unwrap().len(), 3);
    for plot in [
        "ucs-stress-strain.svg",
        "ucs-crack-counts.svg",
        "poroelastic.svg",
        "misfit-history.svg",
    ] {
        let svg = std::fs::read_to_string(cwd.join("runs/r/plots").join(plot)).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("</svg>"), "{plot}");
    }
    std::fs::remove_dir_all(&cwd).ok();
}

/// The synthetic file calibrated by `method` on `threads` threads, 12 evaluations, no
/// diagnosis: its `best.json` without the wall time.
fn twelve_evaluations(method: &str, threads: &str) -> serde_json::Value {
    let cwd = scratch(&format!("{method}{threads}"));
    calibrate_ok(
        &cwd,
        &[
            "--targets",
            SYNTHETIC,
            "--run",
            "r",
            "--method",
            method,
            "--max-evals",
            "12",
            "--threads",
            threads,
            "--no-diagnose",
            "--quiet",
        ],
    );
    let b = best(&cwd.join("runs/r"));
    std::fs::remove_dir_all(&cwd).ok();
    b
}

/// The staged calibration on one thread, run once for the tests that compare with it.
fn staged_on_one_thread() -> &'static serde_json::Value {
    static RUN: std::sync::OnceLock<serde_json::Value> = std::sync::OnceLock::new();
    RUN.get_or_init(|| twelve_evaluations("staged", "1"))
}

#[test]
fn every_method_gives_the_same_result_on_any_thread_count() {
    // The misfit at the file's initial values.
    let start = {
        let out = calibrate(
            Path::new("."),
            &["evaluate", "--targets", SYNTHETIC, "--json"],
        )
        .output()
        .unwrap();
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        v["misfit"].as_f64().unwrap()
    };
    // Staged runs Levenberg–Marquardt stages (Jacobian columns and trial steps side by side),
    // nm its initial simplex and its moving vertices side by side, pso its particles.
    for method in ["staged", "nm", "pso"] {
        let one = match method {
            "staged" => staged_on_one_thread().clone(),
            _ => twelve_evaluations(method, "1"),
        };
        assert_eq!(one, twelve_evaluations(method, "2"), "{method}");
        // The search moved the parameters off their start towards the truth, even the swarm
        // in its one and a half generations.
        assert!(
            one["misfit"].as_f64().unwrap() < 0.25 * start,
            "{method}: {} from {start}",
            one["misfit"]
        );
    }
}

#[test]
fn a_killed_run_resumes_to_the_identical_result() {
    let args = [
        "--targets",
        SYNTHETIC,
        "--run",
        "r",
        "--max-evals",
        "12",
        "--no-diagnose",
        "--quiet",
    ];
    let cut = scratch("cut");
    let mut child = calibrate(&cut, &args).spawn().unwrap();
    // Kill once a few results are in the log, mid-way through the run.
    let log = cut.join("runs/r/evaluations.jsonl");
    let start = std::time::Instant::now();
    while std::fs::read_to_string(&log).map_or(0, |t| t.lines().count()) < 6 {
        assert!(start.elapsed().as_secs() < 120, "the run makes progress");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    assert!(
        !cut.join("runs/r/best.json").exists(),
        "killed before the end"
    );
    // A torn last line, as a kill during a write leaves it.
    let mut f = std::fs::OpenOptions::new().append(true).open(&log).unwrap();
    std::io::Write::write_all(&mut f, b"{\"key\": \"half a rec").unwrap();
    drop(f);

    let resumed = calibrate(&cut, &["--resume", "runs/r", "--quiet"])
        .output()
        .unwrap();
    assert!(
        resumed.status.success(),
        "{}",
        String::from_utf8_lossy(&resumed.stderr)
    );
    assert!(
        String::from_utf8_lossy(&resumed.stderr).contains("unreadable"),
        "the torn record is reported"
    );
    // As the uninterrupted run (the staged one; results do not depend on the threads).
    assert_eq!(*staged_on_one_thread(), best(&cut.join("runs/r")));
    std::fs::remove_dir_all(&cut).ok();
}

/// A six-evaluation calibration, without diagnosis, of the synthetic file's UCS test alone
/// with `parameters` and `targets` in place of its own; the scratch directory it ran in.
fn ucs_only(name: &str, parameters: serde_json::Value, targets: serde_json::Value) -> PathBuf {
    let cwd = ucs_only_file(name, parameters, targets);
    calibrate_ok(&cwd, &[&UCS_ONLY_RUN[..], &["--no-diagnose"]].concat());
    cwd
}

/// The calibration of [`ucs_only`]'s `t.json`: six evaluations into `runs/r`.
const UCS_ONLY_RUN: [&str; 7] = [
    "--targets",
    "t.json",
    "--run",
    "r",
    "--max-evals",
    "6",
    "--quiet",
];

/// The targets file of [`ucs_only`], `t.json` in a new scratch directory.
fn ucs_only_file(name: &str, parameters: serde_json::Value, targets: serde_json::Value) -> PathBuf {
    let cwd = scratch(name);
    let mut t: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(SYNTHETIC).unwrap()).unwrap();
    t["parameters"] = parameters;
    t["tests"] = serde_json::json!({ "ucs": {} });
    t["targets"] = targets;
    std::fs::write(cwd.join("t.json"), t.to_string()).unwrap();
    cwd
}

#[test]
fn a_failing_simulation_does_not_stop_the_calibration() {
    // Start at φc = 22° under the default φres = 25°: invalid parameters, so the first
    // simulations fail; the simplex's other vertices (φc ≥ 25°) are valid.
    let synthetic: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(SYNTHETIC).unwrap()).unwrap();
    let cwd = ucs_only(
        "failing",
        serde_json::json!([
            { "name": "contact.phi_c_deg", "initial": 22.0, "bounds": [20.0, 40.0] }
        ]),
        serde_json::json!([synthetic["targets"][1].clone()]),
    );
    let log = std::fs::read_to_string(cwd.join("runs/r/evaluations.jsonl")).unwrap();
    assert!(log.contains("\"failure\""), "the failure is logged");
    let b = best(&cwd.join("runs/r"));
    let misfit = b["misfit"].as_f64().unwrap();
    assert!(
        misfit.is_finite() && misfit < 100.0,
        "a valid point won: {misfit}"
    );
    std::fs::remove_dir_all(&cwd).ok();
}

/// A UCS-only calibration with one stiffness free against two measurements of E,
/// `static` and `dynamic` (GPa), 4 tolerances `tol` apart, and `more` targets.
fn rival_e_targets(
    name: &str,
    (e_static, e_dynamic, tol): (f64, f64, f64),
    more: &[serde_json::Value],
) -> PathBuf {
    let (parameters, targets) = rival_e((e_static, e_dynamic, tol), more);
    ucs_only(name, parameters, targets)
}

/// The parameters and targets of [`rival_e_targets`].
fn rival_e(
    (e_static, e_dynamic, tol): (f64, f64, f64),
    more: &[serde_json::Value],
) -> (serde_json::Value, serde_json::Value) {
    let mut targets = vec![
        serde_json::json!({ "name": "E static", "test": "ucs", "property": "E_GPa", "value": e_static, "tol": tol, "unit": "GPa", "source": "model" }),
        serde_json::json!({ "name": "E dynamic", "test": "ucs", "property": "E_GPa", "value": e_dynamic, "tol": tol, "unit": "GPa", "source": "model" }),
    ];
    targets.extend_from_slice(more);
    let parameters = serde_json::json!([
        { "name": "contact.stiffness_n", "initial": 8.0, "bounds": [2.0, 20.0], "scale": "log" }
    ]);
    (parameters, serde_json::Value::Array(targets))
}

#[test]
fn targets_that_no_parameters_meet_together_are_reported_as_conflicting_and_the_fit_meets_one() {
    // Two measurements of E, 4 tolerances apart, and one stiffness to meet both: whatever the
    // fit, at least one is outside, and the report must say that they conflict. Tolerances of
    // 2 GPa: the specimen's own scatter of E (it is a secant at 40-60 % of a peak that moves
    // from point to point, ±0.4 GPa between neighbouring stiffnesses) is then a fifth of one.
    let cwd = rival_e_targets("conflict", (63.8, 71.8, 2.0), &[]);
    let b = best(&cwd.join("runs/r"));
    let rows = b["conflict"]["rows"]
        .as_array()
        .expect("a conflict analysis");
    assert_eq!(rows.len(), 2);
    for r in rows {
        assert_eq!(r["conflicting"], true, "{r}");
        // E is smooth in the stiffness: the simulation bears the prediction out.
        let (p, s) = (
            r["predicted_z"].as_f64().unwrap(),
            r["simulated_z"].as_f64().unwrap(),
        );
        assert!((p - s).abs() < 0.5, "{r}");
        // The least excess is midway: 2 tolerances from each.
        assert!((p.abs() - 2.0).abs() < 0.05, "{r}");
    }
    // Least squares sits midway with both out; the fit is a point of the run with one in.
    let least = &b["least_squares"];
    let gained: Vec<&str> = least["gained"]
        .as_array()
        .unwrap_or_else(|| panic!("the fit is the least-squares minimum: {b}"))
        .iter()
        .map(|g| g.as_str().unwrap())
        .collect();
    assert_eq!(gained.len(), 1, "{least}");
    let names_within = |rows: &serde_json::Value| -> Vec<String> {
        rows.as_array()
            .unwrap()
            .iter()
            .filter(|r| r["within"] == true)
            .map(|r| r["name"].as_str().unwrap().to_string())
            .collect()
    };
    assert!(names_within(&least["targets"]).is_empty(), "{least}");
    assert_eq!(names_within(&b["targets"]), gained, "{b}");
    assert!(b["misfit"].as_f64().unwrap() > least["misfit"].as_f64().unwrap());
    let report = std::fs::read_to_string(cwd.join("runs/r/report.md")).unwrap();
    assert!(
        report.contains("**E static, E dynamic**: predicted and simulated outside"),
        "{report}"
    );
    assert!(report.contains("## How the fit was chosen"), "{report}");
    std::fs::remove_dir_all(&cwd).ok();
}

#[test]
fn a_target_no_parameter_reaches_is_out_of_reach_and_traded_ones_are_a_trade() {
    // One stiffness against three E measurements 2 tolerances apart, and a ν that the
    // stiffness cannot move (kn and ks scale together). The fit meets the middle E: ν is out
    // of reach, and each outer E comes inside only where the middle one is out.
    let cwd = rival_e_targets(
        "reach",
        (64.8, 68.8, 1.0),
        &[
            serde_json::json!(
                { "name": "E mean", "test": "ucs", "property": "E_GPa", "value": 66.8, "tol": 1.0, "unit": "GPa", "source": "model" }
            ),
            serde_json::json!(
                { "name": "nu", "test": "ucs", "property": "nu", "value": 0.1, "tol": 0.02, "unit": "-", "source": "model" }
            ),
        ],
    );
    let b = best(&cwd.join("runs/r"));
    let row = |name: &str| -> serde_json::Value {
        b["attained"]
            .as_array()
            .unwrap()
            .iter()
            .find(|a| a["name"] == name)
            .unwrap_or_else(|| panic!("{name} in {}", b["attained"]))
            .clone()
    };
    let nu = row("nu");
    assert_eq!(nu["within"], 0, "{nu}");
    let sought: Vec<&serde_json::Value> = b["alone"].as_array().unwrap().iter().collect();
    let nu_alone = sought
        .iter()
        .find(|a| a["name"] == "nu")
        .expect("ν sought alone");
    assert_eq!(nu_alone["residual"]["within"], false, "{nu_alone}");
    for (e, other) in [("E static", "E mean"), ("E dynamic", "E mean")] {
        let r = row(e);
        assert!(r["within"].as_u64().unwrap() >= 1, "{r}");
        assert_eq!(r["keeping"], 0, "{r}");
        let by: Vec<&str> = r["excluded_by"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x["name"].as_str().unwrap())
            .collect();
        assert!(by.contains(&other), "{e} excluded by {by:?}");
    }
    let report = std::fs::read_to_string(cwd.join("runs/r/report.md")).unwrap();
    assert!(
        report.contains("**Out of the base model's reach from this fit: nu.**"),
        "{report}"
    );
    assert!(
        report.contains(
            "Within at some points, but at none with every target now within: E static, E dynamic."
        ),
        "{report}"
    );
    std::fs::remove_dir_all(&cwd).ok();
}

#[test]
fn under_a_diagnosis_the_targets_never_within_are_sought_alone_after_it_in_the_time_left() {
    // The reach case above, with the diagnosis on and a budget already spent: the fit is
    // chosen from the search's record, where neither ν nor E dynamic was ever within; both
    // are left unsought and the report says why. A later `calibrate diagnose`, without a
    // budget, seeks them: the fit stays, ν is out of reach, E dynamic comes within alone.
    let (parameters, targets) = rival_e(
        (64.8, 68.8, 1.0),
        &[serde_json::json!(
            { "name": "nu", "test": "ucs", "property": "nu", "value": 0.1, "tol": 0.02, "unit": "-", "source": "model" }
        )],
    );
    let cwd = ucs_only_file("later", parameters, targets);
    calibrate_ok(
        &cwd,
        &[&UCS_ONLY_RUN[..], &["--budget-minutes", "0"]].concat(),
    );
    let run = cwd.join("runs/r");
    let b = best(&run);
    assert_eq!(
        b["not_sought"],
        serde_json::json!(["E dynamic", "nu"]),
        "{b}"
    );
    assert_eq!(b["alone"], serde_json::json!([]), "{b}");
    let raw: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("best.json")).unwrap()).unwrap();
    assert!(raw["pace_s"].as_f64().unwrap() > 0.0, "{raw}");
    let report = std::fs::read_to_string(run.join("report.md")).unwrap();
    assert!(report.contains("| nu | 6 | 0 | 0 |"), "{report}");
    assert!(report.contains("not sought (time budget)"), "{report}");
    assert!(report.contains("## Diagnosis"), "{report}");
    calibrate_ok(
        &cwd,
        &[
            "diagnose",
            "runs/r",
            "--max-mechanisms",
            "0",
            "--max-evals",
            "4",
        ],
    );
    let after = best(&run);
    assert_eq!(after["params"], b["params"]);
    assert_eq!(after["not_sought"], serde_json::json!([]), "{after}");
    let within = |name: &str| {
        after["alone"]
            .as_array()
            .unwrap()
            .iter()
            .find(|a| a["name"] == name)
            .map(|a| a["residual"]["within"].clone())
    };
    assert_eq!(within("nu"), Some(false.into()), "{after}");
    assert_eq!(within("E dynamic"), Some(true.into()), "{after}");
    let report = std::fs::read_to_string(run.join("report.md")).unwrap();
    assert!(
        report.contains("**Out of the base model's reach from this fit: nu.**"),
        "{report}"
    );
    assert!(
        report.contains("within when sought alone (after the diagnosis, at the cost of the other targets): E dynamic."),
        "{report}"
    );
    assert!(report.contains("## Diagnosis"), "{report}");
    std::fs::remove_dir_all(&cwd).ok();
}
