//! `calibrate`: the command line. Parses arguments, calls the library, prints; no physics here.

use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
use clap::{Parser, Subcommand};
use gbm_calibrate::calibrate::{record, run as calib_run, Method};
use gbm_calibrate::diagnosis;
use gbm_calibrate::error::{Error, Result};
use gbm_calibrate::lab::{self, Conditions, LabSetup, TestKind};
use gbm_calibrate::model::mesh::{DEFAULT_DIVISIONS, MAX_DIVISIONS};
use gbm_calibrate::model::params::MicroParams;
use gbm_calibrate::model::physics;
use gbm_calibrate::output;
use gbm_calibrate::pipeline;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Parser)]
#[command(
    name = "calibrate",
    version,
    about = "Grain-based model of brittle rock: simulate laboratory tests, calibrate micro-parameters",
    args_conflicts_with_subcommands = true
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    calibrate: CalibrateArgs,
    /// Under mpirun: seconds a rank may hold one simulation before the run is stopped.
    #[cfg(feature = "mpi")]
    #[arg(long, global = true, default_value_t = 3600)]
    rank_timeout: u64,
}

#[cfg(feature = "mpi")]
impl Cli {
    /// The worker threads the command asks for (all cores when `None`).
    fn threads(&self) -> Option<usize> {
        match &self.command {
            None => self.calibrate.threads,
            Some(Command::Simulate(a)) => a.threads,
            Some(Command::Synth(a)) => a.threads,
            Some(Command::Evaluate { threads, .. })
            | Some(Command::Bench { threads, .. })
            | Some(Command::Diagnose { threads, .. }) => *threads,
            Some(Command::Report { .. }) => None,
        }
    }
}

/// `calibrate --targets FILE` / `calibrate --resume runs/NAME`.
#[derive(clap::Args)]
struct CalibrateArgs {
    /// Targets file to calibrate against (starts a run in runs/NAME).
    #[arg(long, conflicts_with = "resume")]
    targets: Option<PathBuf>,
    /// Run name (default: a time stamp).
    #[arg(long)]
    run: Option<String>,
    /// Search strategy.
    #[arg(long, value_parser = method(), default_value = "staged")]
    method: Method,
    /// Evaluations in all stages together.
    #[arg(long, default_value_t = 40)]
    max_evals: usize,
    /// Continue the run in this directory from its log.
    #[arg(long)]
    resume: Option<PathBuf>,
    /// Worker threads (the tests of an evaluation run side by side).
    #[arg(long)]
    threads: Option<usize>,
    /// No progress on stderr.
    #[arg(long)]
    quiet: bool,
    /// Do not diagnose a fit that leaves targets outside tolerance.
    #[arg(long)]
    no_diagnose: bool,
    /// Wall time of the whole command (minutes): the automatic diagnosis gets what the
    /// calibration leaves and starts no refit that would not end in time.
    #[arg(long, default_value_t = record::COMMAND_BUDGET_MINUTES)]
    budget_minutes: f64,
}

#[derive(Subcommand)]
enum Command {
    /// Run one laboratory test on the embedded simulator.
    Simulate(SimulateArgs),
    /// Run every test of a targets file once, at its initial parameters, and compare with
    /// its targets (one evaluation of the calibration's misfit).
    Evaluate {
        /// The targets file (JSON; see the README).
        #[arg(long)]
        targets: PathBuf,
        /// Worker threads (the file's tests run side by side).
        #[arg(long)]
        threads: Option<usize>,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// The fitted micro-parameters and every target of a finished run.
    Report {
        /// The run directory.
        run: PathBuf,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Locate where a calibrated run misses, name the physics it leaves out, switch it on,
    /// refit and compare (writes runs/NAME/diagnosis.json and a report section).
    Diagnose {
        /// The run directory.
        run: PathBuf,
        /// Evaluations of each refit.
        #[arg(long, default_value_t = 24)]
        max_evals: usize,
        /// Mechanisms to add at most.
        #[arg(long, default_value_t = 2)]
        max_mechanisms: usize,
        /// Worker threads.
        #[arg(long)]
        threads: Option<usize>,
        /// No progress on stderr.
        #[arg(long)]
        quiet: bool,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Recordings made by the model (with any mechanisms on), with noise, in the targets
    /// format; the file does not say which physics made it, the truth goes to --truth.
    Synth(SynthArgs),
    /// Throughput of the simulator on the default UCS test, and the cost of one full
    /// evaluation of a targets file.
    Bench {
        /// Also time one evaluation of this targets file (every test at its initial
        /// parameters, side by side on the worker threads).
        #[arg(long)]
        targets: Option<PathBuf>,
        /// Worker threads for the evaluation.
        #[arg(long)]
        threads: Option<usize>,
        /// Instead, time one Jacobian of the targets file over every free parameter at its
        /// initial values: a calibration's typical batch (spread over the ranks under mpirun).
        #[arg(long, requires = "targets")]
        jacobian: bool,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
}

#[derive(clap::Args)]
struct SynthArgs {
    /// Micro-parameters file (JSON) of the model that makes the recordings.
    #[arg(long)]
    params: Option<PathBuf>,
    /// Mechanisms to switch on (as for simulate).
    #[arg(long, value_delimiter = ',')]
    physics: Vec<String>,
    /// Relative noise (standard deviation; decades for permeabilities).
    #[arg(long, default_value_t = 0.02)]
    noise: f64,
    /// Specimen and noise seed of the recordings.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Specimen seed the written file gives the fit (default: the recordings' seed + 1, another
    /// packing, as no real rock matches the model's).
    #[arg(long)]
    fit_seed: Option<u64>,
    /// Mean grain size (mm).
    #[arg(long, default_value_t = 3.2)]
    grain_size: f64,
    /// Tests to record (default: ucs, brazilian, envelope, permeability, poroelastic).
    #[arg(long, value_delimiter = ',', value_parser = test_kind())]
    tests: Vec<TestKind>,
    /// σ3 of the envelope's biaxial tests (MPa; default 5,10,20).
    #[arg(long, value_delimiter = ',')]
    sigma3: Vec<f64>,
    /// The targets file to write.
    #[arg(long)]
    out: PathBuf,
    /// Where to write the truth (parameters and physics).
    #[arg(long)]
    truth: Option<PathBuf>,
    /// Worker threads.
    #[arg(long)]
    threads: Option<usize>,
}

#[derive(clap::Args)]
struct SimulateArgs {
    /// The test to run.
    #[arg(value_parser = test_kind())]
    test: TestKind,
    /// Micro-parameters file (JSON); defaults are used for anything it leaves out.
    #[arg(long)]
    params: Option<PathBuf>,
    /// Mechanisms beyond the base model, comma-separated: `id` (its typical value) or
    /// `id=value`; ids: crack_closure, bilinear_envelope, shear_dilation, matrix_storage,
    /// heterogeneity, platen_friction.
    #[arg(long, value_delimiter = ',')]
    physics: Vec<String>,
    /// Confining stress σ3 (MPa); a comma-separated series for `envelope`.
    #[arg(long, value_delimiter = ',')]
    sigma3: Vec<f64>,
    /// Pore pressure in the joints for a drained `biaxial` test (MPa).
    #[arg(long, default_value_t = 0.0)]
    pore_pressure: f64,
    /// Pressure difference across the specimen for `permeability` (MPa).
    #[arg(long)]
    dp: Option<f64>,
    /// Specimen seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Mean grain size (mm).
    #[arg(long, default_value_t = 3.2)]
    grain_size: f64,
    /// Zone faces per grain side (each grain meshed into constant-strain triangles); 0 for
    /// uniform-strain grains.
    #[arg(long, default_value_t = DEFAULT_DIVISIONS)]
    zones: usize,
    /// Disc diameter for brazilian and cscbd (mm).
    #[arg(long, default_value_t = 80.0)]
    diameter: f64,
    /// Platen rate as axial strain per step (the quasi-static check halves it).
    #[arg(long)]
    strain_per_step: Option<f64>,
    /// Unbalanced-force ratio above which the platens slow down.
    #[arg(long)]
    equilibrium_ratio: Option<f64>,
    /// Worker threads (tests of a series run side by side).
    #[arg(long)]
    threads: Option<usize>,
    /// Write curves (CSV), the final state (VTK) and a picture (SVG) here.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print one JSON object on stdout.
    #[arg(long)]
    json: bool,
}

/// Names the library's enums answer to, listed in `--help`; parsed here, at the edge.
const LISTED: &str = "clap passes only a listed name";

fn test_kind() -> impl TypedValueParser<Value = TestKind> {
    PossibleValuesParser::new(TestKind::ALL.map(TestKind::name))
        .map(|name| name.parse().expect(LISTED))
}

fn method() -> impl TypedValueParser<Value = Method> {
    PossibleValuesParser::new(Method::ALL.map(|m| PossibleValue::new(m.name()).help(m.what())))
        .map(|name| name.parse().expect(LISTED))
}

fn main() {
    let cli = Cli::parse();
    // Under mpirun every rank but 0 serves simulations and ends here; rank 0 runs the
    // command, and stops the others when its hold on the ranks is dropped.
    #[cfg(feature = "mpi")]
    let ranks = {
        use gbm_calibrate::farm::mpi;
        let timeout = std::time::Duration::from_secs(cli.rank_timeout);
        match mpi::start(cli.threads(), timeout, pipeline::answer) {
            Ok(mpi::Role::Served) => return,
            Ok(role) => role,
            Err(e) => {
                eprintln!("error: {e}");
                std::process::exit(e.exit_code());
            }
        }
    };
    // Without the feature every rank would run the whole command into the same run directory.
    #[cfg(not(feature = "mpi"))]
    if ["OMPI_COMM_WORLD_SIZE", "PMI_SIZE"]
        .iter()
        .any(|v| std::env::var(v).is_ok_and(|n| n != "1"))
    {
        eprintln!("error: started by mpirun, but built without MPI: build with `cargo build --release --features mpi`");
        std::process::exit(2);
    }
    let result = match cli.command {
        None => run_calibration(&cli.calibrate),
        Some(Command::Report { run, json }) => report(&run, json),
        Some(Command::Simulate(args)) => simulate(args),
        Some(Command::Evaluate {
            targets,
            threads,
            json,
        }) => evaluate(&targets, threads, json),
        Some(Command::Bench {
            targets: Some(targets),
            threads,
            jacobian: true,
            json,
        }) => bench_batch(&targets, threads, json),
        Some(Command::Bench {
            targets,
            threads,
            json,
            ..
        }) => bench(targets.as_deref(), threads, json),
        Some(Command::Synth(args)) => synth(args),
        Some(Command::Diagnose {
            run,
            max_evals,
            max_mechanisms,
            threads,
            quiet,
            json,
        }) => {
            let opts = diagnosis::Options {
                refit_evals: max_evals,
                max_mechanisms,
                budget: None,
            };
            diagnose(&run, opts, threads, quiet, json)
        }
    };
    #[cfg(feature = "mpi")]
    drop(ranks);
    if let Err(e) = result {
        eprintln!("error: {e}");
        std::process::exit(e.exit_code());
    }
}

fn positive(option: &str, value: f64) -> Result<f64> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(Error::bad(
            "command line",
            option,
            format!("expected a finite value > 0, got {value}"),
        ))
    }
}

/// Smallest grain size accepted (mm): ~40 000 grains in the UCS specimen.
const MIN_GRAIN_SIZE_MM: f64 = 0.5;

fn setup_from(args: &SimulateArgs) -> Result<LabSetup> {
    let mut setup = LabSetup {
        seed: args.seed,
        grain_size: positive("--grain-size", args.grain_size)? * 1e-3,
        disc_diameter: positive("--diameter", args.diameter)? * 1e-3,
        zone_divisions: args.zones,
        ..LabSetup::default()
    };
    if args.zones > MAX_DIVISIONS {
        return Err(Error::bad(
            "command line",
            "--zones",
            format!(
                "expected 0 (uniform-strain grains) to {MAX_DIVISIONS} zone faces per grain side, got {}",
                args.zones
            ),
        ));
    }
    // At least five grains across the smallest specimen, and no more than ~10⁵ grains.
    let smallest = setup.rect_width.min(setup.disc_diameter);
    if setup.grain_size > smallest / 5.0 || setup.grain_size < MIN_GRAIN_SIZE_MM * 1e-3 {
        return Err(Error::bad(
            "command line",
            "--grain-size",
            format!(
                "expected {MIN_GRAIN_SIZE_MM}..{} mm (at least five grains across the {} mm specimen), got {}",
                smallest / 5.0 * 1e3,
                smallest * 1e3,
                args.grain_size
            ),
        ));
    }
    if let Some(path) = &args.params {
        setup.params = MicroParams::from_file(path)?;
    }
    physics::parse_list(&args.physics, &mut setup.params.physics)?;
    if let Some(r) = args.strain_per_step {
        setup.loading.strain_per_step = positive("--strain-per-step", r)?;
    }
    if let Some(r) = args.equilibrium_ratio {
        setup.loading.equilibrium_ratio = positive("--equilibrium-ratio", r)?;
    }
    Ok(setup)
}

fn simulate(args: SimulateArgs) -> Result<()> {
    let setup = setup_from(&args)?;
    for &s in &args.sigma3 {
        if !(s.is_finite() && (0.0..=200.0).contains(&s)) {
            return Err(Error::bad(
                "command line",
                "--sigma3",
                format!("expected 0..200 MPa, got {s}"),
            ));
        }
    }
    let dp = args.dp.map(|d| positive("--dp", d)).transpose()?;
    if args.test == TestKind::Envelope && args.sigma3.len() == 1 {
        return Err(Error::bad(
            "command line",
            "--sigma3",
            "expected at least two values for envelope",
        ));
    }
    if !(args.pore_pressure.is_finite() && args.pore_pressure >= 0.0) {
        return Err(Error::bad(
            "command line",
            "--pore-pressure",
            "expected a pressure >= 0 MPa",
        ));
    }
    if args
        .sigma3
        .first()
        .is_some_and(|&s3| args.pore_pressure > s3)
    {
        return Err(Error::bad(
            "command line",
            "--pore-pressure",
            "expected at most --sigma3 (the joints would open)",
        ));
    }
    let cond = Conditions {
        sigma3: args.sigma3.iter().map(|s| s * 1e6).collect(),
        dp: dp.map(|d| d * 1e6),
        pore_pressure: args.pore_pressure * 1e6,
    };
    let pool = thread_pool(args.threads)?;
    let start = Instant::now();
    let outcome = pool.install(|| lab::run(args.test, &setup, &cond));
    let wall = start.elapsed().as_secs_f64();
    if let Some(dir) = &args.out {
        output::write_outcome(dir, &outcome)?;
    }
    let report = output::json::simulate_report(&outcome, wall);
    if args.json {
        println!("{report}");
    } else {
        eprintln!("{}", output::json::summary(&outcome, wall));
    }
    Ok(())
}

fn run_calibration(args: &CalibrateArgs) -> Result<()> {
    let dir = match (&args.targets, &args.resume) {
        (_, Some(dir)) => dir.clone(),
        (Some(targets), None) => {
            if args.max_evals < 4 {
                return Err(Error::bad(
                    "command line",
                    "--max-evals",
                    "expected at least 4",
                ));
            }
            if !(args.budget_minutes.is_finite() && args.budget_minutes >= 0.0) {
                return Err(Error::bad(
                    "command line",
                    "--budget-minutes",
                    format!(
                        "expected a number of minutes >= 0, got {}",
                        args.budget_minutes
                    ),
                ));
            }
            let name = args.run.clone().unwrap_or_else(|| {
                let t = std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)
                    .map_or(0, |d| d.as_secs());
                format!("run-{t}")
            });
            calib_run::start(
                targets,
                &PathBuf::from("runs").join(name),
                args.method,
                args.max_evals,
                !args.no_diagnose,
                args.budget_minutes,
            )?
        }
        (None, None) => {
            return Err(Error::bad(
                "command line",
                "--targets",
                "expected --targets FILE, --resume runs/NAME or a subcommand (see --help)",
            ))
        }
    };
    let quiet = args.quiet;
    let say = |m: &str| {
        if !quiet {
            eprintln!("{m}");
        }
    };
    let best = thread_pool(args.threads)?
        .install(|| pipeline::calibrate_and_diagnose(&dir, quiet, say))?;
    let within = best.targets.iter().filter(|r| r.within).count();
    let falling = match &best.convergence {
        Some(c) if c.still_falling => ", still falling",
        _ => "",
    };
    eprintln!(
        "{}: misfit {:.4}{falling}, {within}/{} targets within tolerance, {} evaluations, {:.0} s; report in {}",
        dir.display(),
        best.misfit,
        best.targets.len(),
        best.evaluations,
        best.wall_s,
        dir.join("report.md").display()
    );
    Ok(())
}

fn report(dir: &std::path::Path, json: bool) -> Result<()> {
    let best = record::load_best(dir)?;
    if json {
        let diagnosis = std::fs::read_to_string(dir.join("diagnosis.json"))
            .ok()
            .and_then(|t| serde_json::from_str::<diagnosis::Diagnosis>(&t).ok());
        let named = |params: &[(gbm_calibrate::targets::ParamName, f64)]| {
            params
                .iter()
                .map(|(n, v)| (n.to_string(), *v))
                .collect::<std::collections::BTreeMap<_, _>>()
        };
        let switched_on = |params: &[(gbm_calibrate::targets::ParamName, f64)]| {
            params
                .iter()
                .filter(|(_, v)| *v != 0.0)
                .filter_map(|(n, _)| n.mechanism().map(|m| m.name()))
                .collect::<Vec<_>>()
        };
        let base = serde_json::json!({
            "params": named(&best.params),
            "physics": switched_on(&best.params),
            "targets": best.targets,
            "misfit": best.misfit,
        });
        // After a diagnosis that accepted a mechanism the final model is the extended one,
        // the calibrated base model beside it.
        let extended = diagnosis.as_ref().filter(|d| !d.accepted.is_empty());
        let mut v = match extended {
            Some(d) => serde_json::json!({
                "model": "extended",
                "params": named(&d.params),
                "physics": switched_on(&d.params),
                "targets": d.targets_after,
                "misfit": d.misfit_after,
                "base": base,
            }),
            None => {
                let mut b = base;
                b["model"] = "base".into();
                b
            }
        };
        let rest = serde_json::json!({
            "evaluations": best.evaluations,
            "wall_s": best.wall_s,
            "conflict": best.conflict,
            "attained": best.attained,
            "alone": best.alone,
            "not_sought": best.not_sought,
            "most_within": best.most_within,
            "least_squares": best.least_squares,
            "diagnosis": diagnosis.as_ref().map(diagnosis::report::contract_json),
        });
        for (k, x) in rest.as_object().expect("an object") {
            v[k] = x.clone();
        }
        println!("{v}");
    } else {
        let text = std::fs::read_to_string(dir.join("report.md")).map_err(|e| Error::io(dir, e))?;
        println!("{text}");
    }
    Ok(())
}

fn diagnose(
    dir: &std::path::Path,
    opts: diagnosis::Options,
    threads: Option<usize>,
    quiet: bool,
    json: bool,
) -> Result<()> {
    if opts.refit_evals < 4 {
        return Err(Error::bad(
            "command line",
            "--max-evals",
            "expected at least 4",
        ));
    }
    let say = |m: &str| {
        if !quiet {
            eprintln!("{m}");
        }
    };
    let d = thread_pool(threads)?.install(|| pipeline::diagnose_run(dir, opts, say))?;
    if json {
        println!("{}", diagnosis::report::contract_json(&d));
    } else {
        eprintln!("{}", d.verdict);
    }
    Ok(())
}

fn synth(args: SynthArgs) -> Result<()> {
    let mut params = match &args.params {
        Some(p) => MicroParams::from_file(p)?,
        None => MicroParams::default(),
    };
    physics::parse_list(&args.physics, &mut params.physics)?;
    if !(args.grain_size.is_finite() && (0.5..=12.0).contains(&args.grain_size)) {
        return Err(Error::bad(
            "command line",
            "--grain-size",
            "expected 0.5..12 mm",
        ));
    }
    // Refused now, not after the simulations: where the files are to go must exist.
    let outputs = [("--out", Some(&args.out)), ("--truth", args.truth.as_ref())];
    for (option, path) in outputs {
        let Some(path) = path else { continue };
        let dir = path.parent().filter(|d| !d.as_os_str().is_empty());
        if dir.is_some_and(|d| !d.is_dir()) {
            return Err(Error::bad(
                "command line",
                option,
                format!(
                    "expected a file in an existing directory, got {}",
                    path.display()
                ),
            ));
        }
    }
    let recipe = gbm_calibrate::synth::Recipe {
        params,
        noise: args.noise,
        seed: args.seed,
        fit_seed: args.fit_seed.unwrap_or(args.seed.wrapping_add(1)),
        grain_size_mm: args.grain_size,
        tests: if args.tests.is_empty() {
            gbm_calibrate::synth::default_tests()
        } else {
            args.tests.clone()
        },
        envelope: if args.sigma3.is_empty() {
            gbm_calibrate::synth::DEFAULT_ENVELOPE.to_vec()
        } else {
            args.sigma3.clone()
        },
    };
    let (file, truth) =
        thread_pool(args.threads)?.install(|| gbm_calibrate::synth::synthesise(&recipe))?;
    let pretty =
        |v: &serde_json::Value| serde_json::to_string_pretty(v).expect("JSON values print");
    output::write_atomic(&args.out, pretty(&file).as_bytes())?;
    if let Some(t) = &args.truth {
        output::write_atomic(t, pretty(&truth).as_bytes())?;
    }
    eprintln!("wrote {}", args.out.display());
    Ok(())
}

fn thread_pool(threads: Option<usize>) -> Result<rayon::ThreadPool> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .build()
        .map_err(|e| Error::Internal(e.to_string()))
}

fn evaluate(path: &std::path::Path, threads: Option<usize>, json: bool) -> Result<()> {
    use gbm_calibrate::calibrate::evaluator::Evaluator;
    use gbm_calibrate::targets::{misfit, Target, Targets};
    let targets = Targets::from_file(path)?;
    let initial: Vec<f64> = targets.parameters.iter().map(|p| p.initial).collect();
    let start = Instant::now();
    let eval = Evaluator::new(&targets, None, Vec::new())?;
    let all: Vec<&Target> = targets.targets.iter().collect();
    let residuals = thread_pool(threads)?.install(|| eval.residuals(&initial, &all));
    let m = misfit::misfit(&residuals);
    let wall = start.elapsed().as_secs_f64();
    if json {
        let v = serde_json::json!({
            "params": targets.parameters.iter().map(|p| (p.name.to_string(), p.initial)).collect::<std::collections::BTreeMap<_, _>>(),
            "targets": residuals,
            "misfit": m,
            "evaluations": 1,
            "wall_s": wall,
        });
        println!("{v}");
    } else {
        eprintln!(
            "{:<32} {:>12} {:>10} {:>12} {:>8}  within",
            "target", "value", "tol", "achieved", "z"
        );
        for r in &residuals {
            eprintln!(
                "{:<32} {:>12.4} {:>10.4} {:>12.4} {:>8.2}  {}",
                r.name,
                r.target,
                r.tol,
                r.achieved,
                r.z,
                if r.within { "yes" } else { "no" }
            );
        }
        let within = residuals.iter().filter(|r| r.within).count();
        eprintln!(
            "misfit {m:.3} (weighted mean z²), {within}/{} within tolerance, {wall:.1} s",
            residuals.len()
        );
    }
    Ok(())
}

fn bench_batch(path: &std::path::Path, threads: Option<usize>, json: bool) -> Result<()> {
    use gbm_calibrate::calibrate::evidence;
    let targets = gbm_calibrate::targets::Targets::from_file(path)?;
    let c = thread_pool(threads)?.install(|| evidence::jacobian_cost(&targets))?;
    if json {
        println!("{}", serde_json::json!({ "jacobian": c }));
    } else {
        eprintln!(
            "one Jacobian over {} parameters: {} simulations ({:.1} s of work) in {:.1} s on {} rank(s), {} threads on rank 0",
            c.columns, c.simulations, c.simulation_s, c.wall_s, c.ranks, c.threads
        );
    }
    Ok(())
}

fn bench(targets: Option<&std::path::Path>, threads: Option<usize>, json: bool) -> Result<()> {
    use gbm_calibrate::lab::bench;
    use gbm_calibrate::targets::Targets;
    let evaluation = match targets {
        Some(path) => {
            let targets = Targets::from_file(path)?;
            let pool = thread_pool(threads)?;
            Some(pool.install(|| gbm_calibrate::calibrate::job::evaluation_cost(&targets)))
        }
        None => None,
    };
    let setup = LabSetup::default();
    let b = bench::ucs_throughput(&setup);
    let sweep = bench::resolution_sweep(&setup, 300);
    if json {
        let v =
            serde_json::json!({ "ucs": b, "resolution_sweep": sweep, "evaluation": evaluation });
        println!("{v}");
    } else {
        eprintln!(
            "UCS: {} grains, {} contacts, {} steps in {:.2} s: {:.1} ns per point per step (one thread)",
            b.grains, b.contacts, b.steps, b.wall_s, b.ns_per_point_step
        );
        for c in &sweep {
            eprintln!(
                "  x{}: {} grains, {} points, {:.0} µs/step, {:.1} ns/point",
                c.factor, c.grains, c.points, c.us_per_step, c.ns_per_point
            );
        }
        if let Some(e) = &evaluation {
            eprintln!(
                "one evaluation of every test: {:.1} s on {} threads",
                e.wall_s, e.threads
            );
            for (test, wall) in &e.tests {
                eprintln!("  {test}: {wall:.1} s");
            }
        }
    }
    Ok(())
}
