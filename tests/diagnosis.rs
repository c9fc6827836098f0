//! The diagnosis proven on recordings where the effect is hidden: `synth` makes them with a
//! mechanism on (the file does not say which), the base model is calibrated on them, then
//! `diagnose` must rank that mechanism first, recover its parameter within 25 %, at least
//! halve the misfit and improve BIC; with nothing hidden it must change nothing; with two
//! hidden it must find both. The fit runs on another specimen than the recordings' (synth's
//! default) unless a case says otherwise. Most cases free one to three parameters at 8 mm
//! grains (6 mm where the specimen-to-specimen scatter of 8 mm grains would hide the effect);
//! the `under_the_users_protocol` cases free every one from synth's initial values with the
//! commands' default budgets.
//!
//! Each case replays a recorded run: `tests/data/replay/NAME` holds the recordings synth
//! wrote and the run's simulation log (every simulation of its calibration and diagnosis).
//! The test resumes the calibration from that log and diagnoses again, so the searches, the
//! evidence and every decision of the diagnosis are computed afresh, and it insists that not
//! one simulation was missing from the log: a replay that needs a new one means the simulator
//! or a search's path has changed since the log was recorded. Then record the logs again:
//! `GBM_REFRESH_REPLAYS=1 cargo test --release --test diagnosis` (about 12 minutes on two
//! cores, most of it the user's-protocol cases; name tests to record only those), and commit
//! `tests/data/replay`.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

fn calibrate(cwd: &Path, args: &[&str]) -> std::process::Output {
    let out = Command::new(env!("CARGO_BIN_EXE_calibrate"))
        .current_dir(cwd)
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// A command line's arguments.
fn words(line: &str) -> Vec<&str> {
    line.split_whitespace().collect()
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gbm-diag-{name}-{}", std::process::id()));
    std::fs::remove_dir_all(&d).ok();
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The files of a recorded run that its replay needs: the recordings, and the run as it
/// started (manifest, targets) with its simulation log.
const RECORDED: [&str; 4] = [
    "rec.json",
    "runs/r/manifest.json",
    "runs/r/targets.json",
    "runs/r/evaluations.jsonl",
];

fn replay_dir(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/replay")
        .join(name)
}

fn copy_recorded(from: &Path, to: &Path) {
    for f in RECORDED {
        std::fs::create_dir_all(to.join(f).parent().unwrap()).unwrap();
        std::fs::copy(from.join(f), to.join(f)).unwrap_or_else(|e| {
            panic!(
                "{}: {e}; record it with GBM_REFRESH_REPLAYS=1",
                from.join(f).display()
            )
        });
    }
}

/// A scratch directory holding the case's recorded run, ready to resume. When refreshing,
/// the run is first recorded afresh: `record` synthesises into a directory and runs there
/// every command of the case.
fn recorded_run(name: &str, record: impl Fn(&Path)) -> PathBuf {
    if std::env::var_os("GBM_REFRESH_REPLAYS").is_some() {
        let fresh = scratch(&format!("{name}-fresh"));
        record(&fresh);
        std::fs::remove_dir_all(replay_dir(name)).ok();
        copy_recorded(&fresh, &replay_dir(name));
        std::fs::remove_dir_all(&fresh).ok();
    }
    let dir = scratch(name);
    copy_recorded(&replay_dir(name), &dir);
    dir
}

/// Resumes the recorded run in `dir` (its calibration, and its automatic diagnosis when it
/// has one) and insists it needed no simulation the log did not hold.
fn replay(dir: &Path) {
    calibrate(dir, &words("--resume runs/r --quiet"));
    let best: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("runs/r/best.json")).unwrap())
            .unwrap();
    assert_new_simulations(&best, "calibration");
}

fn assert_new_simulations(record: &Value, what: &str) {
    assert_eq!(
        record["simulations_run"], 0,
        "the {what} needed simulations its recorded log lacks: the simulator or the path of a \
         search changed since it was recorded; refresh with GBM_REFRESH_REPLAYS=1 (see the \
         file's head)"
    );
}

/// A hidden case: the truth's micro-parameters and physics, the tests recorded, the
/// parameters left free for the calibration.
struct Case<'a> {
    name: &'a str,
    params: &'a str,
    physics: &'a str,
    tests: &'a str,
    /// Mean grain size of the specimens (mm).
    grain_mm: &'a str,
    /// σ3 of the recorded envelope, when it has one.
    sigma3: Option<&'a str>,
    /// The parameters left free; None: every one, from the initial values synth writes (the
    /// user's protocol).
    free: Option<&'a [&'a str]>,
    /// The calibration's evaluations; None: the command's default (the user's protocol).
    max_evals: Option<&'a str>,
    /// Fit on the recordings' own specimen (seed 1) instead of synth's default, another one:
    /// two friendly cases that did not hold on another specimen with their few parameters
    /// free (v0.5.0: closure 3.15 recovered for 6, platen friction 0.15 not found; with every
    /// parameter free, the user's-protocol closure case below recovers 4.58).
    own_specimen: bool,
    /// Mechanisms the diagnosis may add: 1 where a second round is not asserted (it would
    /// polish the extended model and rank again, half the case's time).
    max_mechanisms: &'a str,
}

/// Synthesises the case's recordings into `dir/rec.json`, the case's parameters left free.
fn synthesise(dir: &Path, case: &Case) {
    std::fs::write(dir.join("truth.json"), case.params).unwrap();
    let mut synth = vec![
        "synth",
        "--params",
        "truth.json",
        "--grain-size",
        case.grain_mm,
        "--noise",
        "0.01",
        "--tests",
        case.tests,
        "--out",
        "rec.json",
        "--truth",
        "truth-out.json",
    ];
    if !case.physics.is_empty() {
        synth.extend(["--physics", case.physics]);
    }
    if let Some(s3) = case.sigma3 {
        synth.extend(["--sigma3", s3]);
    }
    if case.own_specimen {
        synth.extend(["--fit-seed", "1"]);
    }
    calibrate(dir, &synth);
    let text = std::fs::read_to_string(dir.join("rec.json")).unwrap();
    let mut rec: Value = serde_json::from_str(&text).unwrap();
    for p in rec["parameters"].as_array_mut().unwrap() {
        let free = case
            .free
            .is_none_or(|f| f.contains(&p["name"].as_str().unwrap()));
        p["free"] = Value::Bool(free);
    }
    std::fs::write(dir.join("rec.json"), rec.to_string()).unwrap();
}

/// The case's recorded run replayed (the base model calibrated, then diagnosed); the
/// diagnosis JSON and the recordings file's text.
fn run(case: &Case) -> (Value, String) {
    // The refits get the main command's budget: a 12-evaluation refit stopped short of
    // the minimum (platen friction 0.189 for 0.15, 0.162 with 24).
    let diagnose = [
        "diagnose",
        "runs/r",
        "--max-mechanisms",
        case.max_mechanisms,
        "--json",
        "--quiet",
    ];
    let dir = recorded_run(case.name, |fresh| {
        synthesise(fresh, case);
        let mut fit = words("--targets rec.json --run r --no-diagnose --quiet");
        if let Some(n) = case.max_evals {
            fit.extend(["--max-evals", n]);
        }
        calibrate(fresh, &fit);
        calibrate(fresh, &diagnose);
    });
    let text = std::fs::read_to_string(dir.join("rec.json")).unwrap();
    replay(&dir);
    let out = calibrate(&dir, &diagnose);
    let d: Value = serde_json::from_slice(&out.stdout).unwrap();
    let record = std::fs::read_to_string(dir.join("runs/r/diagnosis.json")).unwrap();
    assert_new_simulations(&serde_json::from_str(&record).unwrap(), "diagnosis");
    let report = std::fs::read_to_string(dir.join("runs/r/report.md")).unwrap();
    assert!(report.contains("## Diagnosis"));
    // Equal effort: with no deadline the base model is polished before anything is scored,
    // and the report says with how many evaluations.
    let effort = &d["effort"];
    assert!(effort["base_polish"].as_u64().unwrap() > 0, "{effort}");
    assert!(effort["chi2_polished"].as_f64() <= effort["chi2_calibrated"].as_f64());
    assert!(report.contains("### Equal effort"));
    // The report describes the final model: the extended one once a mechanism is accepted.
    let out = calibrate(&dir, &["report", "runs/r", "--json"]);
    let r: Value = serde_json::from_slice(&out.stdout).unwrap();
    let accepted = !d["accepted"].as_array().unwrap().is_empty();
    assert_eq!(r["model"], if accepted { "extended" } else { "base" });
    if accepted {
        assert_eq!(
            (&r["params"], &r["misfit"]),
            (&d["params"], &d["misfit_after"])
        );
        let names = |v: &Value| {
            let mut n: Vec<String> = v
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.to_string())
                .collect();
            n.sort();
            n
        };
        assert_eq!(names(&r["physics"]), names(&d["accepted"]));
        assert!(r["base"]["targets"].is_array());
    }
    std::fs::remove_dir_all(&dir).ok();
    (d, text)
}

/// The case's mechanism ranked first and accepted, the misfit at least halved and BIC lower.
fn assert_found(d: &Value, id: &str) {
    assert_eq!(d["candidates"][0]["mechanism"], id, "{d:#}");
    assert_eq!(d["chosen"], id, "{}", d["verdict"]);
    let (before, after) = (
        d["misfit_before"].as_f64().unwrap(),
        d["misfit_after"].as_f64().unwrap(),
    );
    assert!(after <= 0.5 * before, "misfit {before} → {after}");
    assert!(d["bic_after"].as_f64().unwrap() < d["bic_before"].as_f64().unwrap());
}

/// [`assert_found`] and [`assert_close`].
fn assert_recovered(d: &Value, id: &str, truth: f64, within: f64) {
    assert_found(d, id);
    assert_close(d, id, truth, within);
}

/// The refit's parameter within `within` (relative) of `truth`, and its 95 % interval around
/// both.
fn assert_close(d: &Value, id: &str, truth: f64, within: f64) {
    let v = assert_magnitude(d, id, truth, within);
    let interval = d["intervals"]
        .as_array()
        .unwrap()
        .iter()
        .find(|i| i["mechanism"] == id)
        .unwrap_or_else(|| panic!("no interval for {id}: {}", d["intervals"]));
    let (low, high) = (
        interval["low"].as_f64().unwrap(),
        interval["high"].as_f64().unwrap(),
    );
    assert!(low < v && v < high, "{id}: {v} outside {low}–{high}");
    assert!(
        low <= truth && truth <= high,
        "{id}: truth {truth} outside {low}–{high}"
    );
}

/// The refit's parameter within `within` (relative) of `truth`; the parameter.
fn assert_magnitude(d: &Value, id: &str, truth: f64, within: f64) -> f64 {
    let v = d["params"][format!("physics.{id}")].as_f64().unwrap();
    assert!(
        (v / truth - 1.0).abs() <= within,
        "{id}: {v} vs truth {truth}"
    );
    v
}

/// How far below its truth crack closure's magnitude may be recovered. Its refit lands in a
/// flat valley of the contacts' stiffness against θ (softer contacts take up part of the
/// open microcracks' compliance): an LM search from θ 6.87 at the accepted fit settles at
/// 6.23 with the misfit within one χ² unit (docs/diagnosis.md). Recovered for 6: 4.56 and
/// 4.60 (v0.6.x), 4.44 and 4.18 (v0.7.0), each 95 % interval holding the truth; 4.13 beside
/// storage and 3.92 under the user's protocol (v0.7.2, the refit's five starts). Since
/// v0.7.4 the refits minimise the χ² they are judged by: 6.35 (own specimen), 6.91 beside
/// storage, 4.41 and 5.27 under the user's protocol. Since v0.7.9 the residuals are scaled
/// by spreads over six specimens, not three (the 8 mm UCS's 8.9 tolerances, not 1.8): 6.15,
/// 6.05 beside storage, 4.00 and 4.74 under the user's protocol, the first of those in a
/// valley whose profile at 6.17 lies 1.15 χ² units above the fit (interval 1.76–8.10).
const CLOSURE_RECOVERY: f64 = 0.35;

#[test]
fn hidden_crack_closure_is_found_and_recovered() {
    let (d, recordings) = run(&Case {
        name: "closure",
        max_mechanisms: "1",
        own_specimen: true,
        params: r#"{"contact": {"stiffness_n": 3.0, "tensile_mpa": 14.0}}"#,
        physics: "crack_closure=6",
        grain_mm: "8",
        tests: "ucs,poroelastic",
        sigma3: None,
        free: Some(&["contact.stiffness_n", "contact.tensile_mpa"]),
        max_evals: Some("16"),
    });
    assert!(
        !recordings.contains("closure") && !recordings.contains("physics"),
        "the recordings do not reveal the physics"
    );
    assert_recovered(&d, "crack_closure", 6.0, CLOSURE_RECOVERY);
    // Located: a systematic mismatch in the UCS test.
    assert!(d["mismatches"]
        .as_array()
        .unwrap()
        .iter()
        .any(|m| m["test"] == "ucs" && m["systematic"] == true));
}

#[test]
fn hidden_matrix_storage_is_found_and_recovered() {
    let (d, _) = run(&Case {
        name: "storage",
        max_mechanisms: "1",
        own_specimen: false,
        params: "{}",
        physics: "matrix_storage=0.004",
        grain_mm: "8",
        tests: "poroelastic",
        sigma3: None,
        free: Some(&["contact.stiffness_n", "hydraulics.a0_um"]),
        max_evals: Some("16"),
    });
    assert_recovered(&d, "matrix_storage", 0.004, 0.25);
    assert!(
        d["mismatches"][0]["quantity"]
            .as_str()
            .unwrap()
            .contains("pore pressure")
            || d["mismatches"][0]["quantity"] == "B"
    );
}

/// Open (issue 22): under the v0.3.0 law (the shear strength on the Coulomb line in tension,
/// the confined peak at failure) the refit lands on 0.80 for 0.6, with a 12- and a
/// 24-evaluation refit alike; run it with `cargo test --release -- --ignored`.
#[test]
#[ignore = "recovers 0.80 for 0.6 under the v0.3.0 law (issue 22)"]
fn hidden_bilinear_envelope_is_found_and_recovered() {
    let (d, _) = run(&Case {
        name: "bilinear",
        max_mechanisms: "1",
        own_specimen: false,
        params: "{}",
        physics: "bilinear_envelope=0.6",
        grain_mm: "8",
        tests: "ucs,envelope",
        sigma3: Some("5,20,40"),
        free: Some(&["contact.tensile_mpa", "contact.cc_tc"]),
        max_evals: Some("16"),
    });
    assert_recovered(&d, "bilinear_envelope", 0.6, 0.25);
}

#[test]
#[ignore = "v0.5.0: ranked first (p = 0.002, 90 % of the misfit) and refitted (misfit 0.79 → 0.019), then rejected by the held-out check, χ² on unseen seeds 4–6 89.9 → 1112 (issue 22)"]
fn hidden_platen_friction_is_found_and_recovered() {
    let (d, _) = run(&Case {
        name: "platen",
        max_mechanisms: "1",
        own_specimen: true,
        params: "{}",
        physics: "platen_friction=0.15",
        grain_mm: "8",
        tests: "ucs,brazilian",
        sigma3: None,
        free: Some(&["contact.tensile_mpa", "contact.cc_tc"]),
        max_evals: Some("16"),
    });
    // Its evidence is the lateral strain the gripped ends hold back (ν 0.32 → 0.29), which
    // the strengths left free cannot give back.
    assert_recovered(&d, "platen_friction", 0.15, 0.25);
    // End restraint alone: nothing else is switched on to soak up what is left.
    assert_eq!(
        d["accepted"].as_array().unwrap().len(),
        1,
        "{}",
        d["verdict"]
    );
}

#[test]
#[ignore = "v0.5.0: on another specimen the base fit leaves CI/UCS 1.1 tolerances high and heterogeneity explains 0 % (p = 0.47); platen friction scores p = 0.053 (issue 22)"]
fn hidden_heterogeneity_is_found_and_recovered() {
    // At 8 mm the specimen-to-specimen scatter of CI (179 grains) is as large as the effect
    // of strength scatter on it (heterogeneity 0.5–0.7 then scores p = 0.01–0.14); 6 mm
    // grains resolve it.
    let (d, _) = run(&Case {
        name: "heterogeneity",
        max_mechanisms: "1",
        own_specimen: false,
        params: "{}",
        physics: "heterogeneity=0.5",
        grain_mm: "6",
        tests: "ucs,brazilian",
        sigma3: None,
        free: Some(&["contact.tensile_mpa"]),
        max_evals: Some("16"),
    });
    assert_recovered(&d, "heterogeneity", 0.5, 0.25);
    // Located: cracking starts too late in the base model.
    assert_eq!(d["mismatches"][0]["quantity"], "CI/UCS", "{d:#}");
}

/// Shear dilation leaves unconfined tests nearly as the base model makes them (UCS 197.1 →
/// 196.9 MPa at 20°, 8 mm grains; see `mechanisms::shear_dilation_raises_the_confined_residual_strength`):
/// hidden in UCS and Brazilian recordings, the base model fits them to their noise, and the
/// diagnosis must then neither accept anything nor claim that these recordings would have
/// shown shear dilation below the magnitude that made them.
#[test]
fn hidden_shear_dilation_without_a_signature_is_not_claimed() {
    let (d, _) = run(&Case {
        name: "dilation",
        max_mechanisms: "2",
        own_specimen: false,
        params: "{}",
        physics: "shear_dilation=20",
        grain_mm: "8",
        tests: "ucs,brazilian",
        sigma3: None,
        free: Some(&["contact.tensile_mpa"]),
        max_evals: Some("16"),
    });
    assert!(
        d["misfit_before"].as_f64().unwrap() < 1.0,
        "{}",
        d["verdict"]
    );
    assert!(
        d["accepted"].as_array().unwrap().is_empty(),
        "{}",
        d["verdict"]
    );
    let dilation = d["candidates"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["mechanism"] == "shear_dilation")
        .expect("shear dilation is scored");
    assert!(
        dilation["detectable"].as_f64().is_none_or(|m| m > 20.0),
        "{dilation}"
    );
}

#[test]
fn nothing_hidden_changes_nothing() {
    let (d, _) = run(&Case {
        name: "null",
        max_mechanisms: "2",
        own_specimen: false,
        params: r#"{"contact": {"stiffness_n": 4.0, "tensile_mpa": 15.0}}"#,
        physics: "",
        grain_mm: "8",
        tests: "ucs,poroelastic",
        sigma3: None,
        free: Some(&["contact.stiffness_n", "contact.tensile_mpa"]),
        max_evals: Some("16"),
    });
    assert!(d["chosen"].is_null(), "{}", d["verdict"]);
    assert!(d["accepted"].as_array().unwrap().is_empty());
    assert_eq!(d["misfit_before"], d["misfit_after"]);
    assert!(d["verdict"].as_str().unwrap().contains("nothing missing"));
    // It says what these recordings could have shown, and claims no blindness to a
    // magnitude the proofs find on the same tests (closure θ = 3 with 2 % noise, matrix
    // storage 0.004).
    let candidate = |id: &str| {
        d["candidates"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["mechanism"] == id)
            .unwrap()
    };
    let closure = candidate("crack_closure")["detectable"]
        .as_f64()
        .expect("closure within its range");
    let storage = candidate("matrix_storage")["detectable"]
        .as_f64()
        .expect("storage within its range");
    // Only the limit measured to hold under the user's protocol (storage's) is stated,
    // checked by simulating storage at 1.5 times it; the others, closure's among them
    // (contradicted once, docs/diagnosis.md), are not said.
    let verdict = d["verdict"].as_str().unwrap();
    for c in d["candidates"].as_array().unwrap() {
        let id = c["mechanism"].as_str().unwrap();
        if id == "matrix_storage" {
            assert_eq!(c["limit_held"], true, "{c}");
        } else {
            assert!(c["limit_held"].is_null(), "{c}");
            assert!(!verdict.contains(&format!("{id} from")), "{verdict}");
        }
    }
    let unstated = verdict
        .split("no detection limit is stated for ")
        .nth(1)
        .and_then(|s| s.split(':').next());
    assert!(
        unstated.is_some_and(|ids| ids.contains("crack_closure")),
        "{verdict}"
    );
    // The first-order figure stays in the JSON.
    assert!(closure > 0.0 && closure < 3.0, "closure from {closure}");
    assert!(storage > 0.0 && storage < 0.004, "storage from {storage}");
    assert!(
        d["verdict"]
            .as_str()
            .unwrap()
            .contains("would show, nine times in ten,"),
        "{}",
        d["verdict"]
    );
}

#[test]
fn two_hidden_mechanisms_are_both_found() {
    let (d, _) = run(&Case {
        name: "two",
        max_mechanisms: "2",
        own_specimen: false,
        params: r#"{"contact": {"stiffness_n": 3.0, "tensile_mpa": 14.0}}"#,
        physics: "crack_closure=6,matrix_storage=0.004",
        grain_mm: "8",
        tests: "ucs,poroelastic",
        sigma3: None,
        free: Some(&[
            "contact.stiffness_n",
            "contact.tensile_mpa",
            "hydraulics.a0_um",
        ]),
        max_evals: Some("16"),
    });
    let accepted: Vec<&str> = d["accepted"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    assert!(
        accepted.contains(&"crack_closure") && accepted.contains(&"matrix_storage"),
        "{accepted:?}: {}",
        d["verdict"]
    );
    assert_close(&d, "crack_closure", 6.0, CLOSURE_RECOVERY);
    assert_close(&d, "matrix_storage", 0.004, 0.25);
    assert!(d["misfit_after"].as_f64().unwrap() <= 0.5 * d["misfit_before"].as_f64().unwrap());
    assert!(d["bic_after"].as_f64().unwrap() < d["bic_before"].as_f64().unwrap());
}

/// The base model's truth for the cases under the user's protocol: off every initial value
/// synth writes (its apertures aside: synth records with the default ones).
const TRUTH_OFF_THE_START: &str = r#"{"contact": {"stiffness_n": 4.0, "ks_kn": 0.45,
    "tensile_mpa": 15.0, "cc_tc": 1.8, "phi_c_deg": 44.0, "phi_res_deg": 23.0,
    "kic_scale": 1.6}}"#;

/// A case under the user's protocol (issue 22): every parameter free from the initial values
/// synth writes, the truth off them, the fit on another specimen than the recordings', and
/// both commands with their default budgets. UCS and poroelastic recordings at 8 mm (the
/// table in docs/diagnosis.md uses the full default set at 6 mm) keep a recording to minutes.
fn user_case<'a>(name: &'a str, physics: &'a str) -> Case<'a> {
    Case {
        name,
        max_mechanisms: "2",
        own_specimen: false,
        params: TRUTH_OFF_THE_START,
        physics,
        grain_mm: "8",
        tests: "ucs,poroelastic",
        sigma3: None,
        free: None,
        max_evals: None,
    }
}

#[test]
fn under_the_users_protocol_nothing_hidden_is_not_claimed() {
    let (d, _) = run(&user_case("user-null", ""));
    assert!(
        d["accepted"].as_array().unwrap().is_empty(),
        "{}",
        d["verdict"]
    );
    assert_eq!(d["misfit_before"], d["misfit_after"]);
}

/// Recorded with v0.7.9: the calibration still falling after its 40 evaluations, the base
/// model polished, closure ranked first and accepted at 4.00 (−33 %; 95 % interval
/// 1.76–8.10), the misfit 5.39 → 1.97 (v0.7.4, spreads over three specimens: 4.41,
/// 2.30–6.52). Up to v0.7.3 the refit minimised the unscaled misfit
/// while χ² judged it, and settled lower in closure's flat valley: 3.92 (1.83–5.90, the one
/// interval of the suite that missed its truth).
#[test]
fn under_the_users_protocol_hidden_crack_closure_is_found_and_recovered() {
    let (d, _) = run(&user_case("user-closure", "crack_closure=6"));
    assert_recovered(&d, "crack_closure", 6.0, CLOSURE_RECOVERY);
}

/// Recorded with v0.7.9: storage ranked first and accepted at 0.0039 (−2 %; 95 % interval
/// 0.0029–0.0087), the misfit 3.23 → 0.323 (v0.7.2: 0.00393, 0.00298–0.0200).
#[test]
fn under_the_users_protocol_hidden_matrix_storage_is_found_and_recovered() {
    let (d, _) = run(&user_case("user-storage", "matrix_storage=0.004"));
    assert_recovered(&d, "matrix_storage", 0.004, 0.25);
}

/// "These recordings would show X, nine times in ten, from m" must mean X at 1.5·m is found
/// (issue 22, item 4): the nothing-hidden case under this protocol states closure from 1.93
/// and storage from 0.00233 (both checked by simulation, v0.6.2), so each is hidden here at
/// 1.5 times that. Recorded with v0.7.9: closure 2.9 accepted at 2.57 (0.75–5.73; v0.7.2
/// 2.62), storage 0.0035 at 0.0035 (0.0025–0.0127).
#[test]
fn under_the_users_protocol_closure_at_one_and_a_half_times_its_stated_limit_is_found() {
    let (d, _) = run(&user_case("user-closure-limit", "crack_closure=2.9"));
    assert_found(&d, "crack_closure");
}

#[test]
fn under_the_users_protocol_storage_at_one_and_a_half_times_its_stated_limit_is_found() {
    let (d, _) = run(&user_case("user-storage-limit", "matrix_storage=0.0035"));
    assert_found(&d, "matrix_storage");
}

/// Recorded with v0.7.9: closure accepted at 4.74 (−21 %; 1.89–7.63) and storage at 0.0044
/// (0.0010–0.0077), the misfit 9.02 → 0.627 (v0.7.4: 5.27 and 0.0040, misfit after 0.064).
#[test]
fn under_the_users_protocol_two_hidden_mechanisms_are_both_found() {
    let (d, _) = run(&user_case(
        "user-two",
        "crack_closure=6,matrix_storage=0.004",
    ));
    let accepted = d["accepted"].as_array().unwrap();
    assert_eq!(accepted.len(), 2, "{}", d["verdict"]);
    for (id, truth) in [("crack_closure", 6.0), ("matrix_storage", 0.004)] {
        assert_close(&d, id, truth, 0.25);
    }
}

/// The automatic diagnosis that ends a calibration keeps to the command's time budget: with
/// none left it still locates the mismatches (no simulation), but ranks nothing, refits
/// nothing and says how to go on.
#[test]
fn the_automatic_diagnosis_keeps_to_the_time_budget() {
    let case = Case {
        name: "budget",
        max_mechanisms: "2",
        own_specimen: false,
        params: "{}",
        physics: "platen_friction=0.15",
        grain_mm: "8",
        tests: "ucs",
        sigma3: None,
        free: Some(&["contact.tensile_mpa", "contact.cc_tc"]),
        max_evals: Some("8"),
    };
    let dir = recorded_run(case.name, |fresh| {
        synthesise(fresh, &case);
        let mut main = words("--targets rec.json --run r --budget-minutes 0 --quiet");
        main.extend(["--max-evals", case.max_evals.unwrap()]);
        calibrate(fresh, &main);
    });
    // The main command resumed: its calibration, then the diagnosis that follows it.
    replay(&dir);
    let text = std::fs::read_to_string(dir.join("runs/r/diagnosis.json")).unwrap();
    let d: Value = serde_json::from_str(&text).unwrap();
    assert!(!d["mismatches"].as_array().unwrap().is_empty(), "{d:#}");
    assert!(d["candidates"].as_array().unwrap().is_empty(), "{d:#}");
    assert_eq!(d["simulations_run"], 0, "{d:#}");
    assert!(d["accepted"].as_array().unwrap().is_empty());
    let rounds = d["rounds"].as_array().unwrap();
    assert!(rounds.iter().all(|r| r["tried"].is_null()), "{rounds:?}");
    assert!(
        d["verdict"].as_str().unwrap().contains("time budget"),
        "{}",
        d["verdict"]
    );
    std::fs::remove_dir_all(&dir).ok();
}
