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
    // Where synth's files cannot go is refused before its simulations.
    assert_bad_input(
        &calibrate(&[
            "synth",
            "--tests",
            "brazilian",
            "--out",
            "/nonexistent/r.json",
        ]),
        "--out",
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

/// The one piece of an ASCII `.vtu` file, as a VTK reader (vtkio) reads it.
fn read_vtu(path: &std::path::Path) -> vtkio::model::UnstructuredGridPiece {
    let vtk = vtkio::Vtk::import(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let vtkio::model::DataSet::UnstructuredGrid { mut pieces, .. } = vtk.data else {
        panic!("{} is not an unstructured grid", path.display());
    };
    assert_eq!(pieces.len(), 1);
    match pieces.remove(0) {
        vtkio::model::Piece::Inline(p) => *p,
        _ => panic!("{}: the piece is not inline", path.display()),
    }
}

/// A named array of `data` (point or cell), as f64 values.
fn array(data: &[vtkio::model::Attribute], name: &str) -> Vec<f64> {
    data.iter()
        .find_map(|a| match a {
            vtkio::model::Attribute::DataArray(d) if d.name == name => d.data.cast_into(),
            _ => None,
        })
        .unwrap_or_else(|| panic!("no array {name}"))
}

/// The final state and the flow network read back through a VTK reader: every cell and
/// point array as long as the grid, the cracked contacts as lines with the crack CSV's
/// modes, the pore pressures within the boundary pressures.
#[test]
fn the_vtk_files_read_back_through_a_vtk_reader() {
    use vtkio::model::CellType;
    let dir = std::env::temp_dir().join(format!("gbm-vtu-{}", std::process::id()));
    let out = calibrate(&[
        "simulate",
        "permeability",
        "--grain-size",
        "8",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    let state = read_vtu(&dir.join("permeability-final.vtu"));
    let points = state.points.len() / 3;
    let cells = state.cells.types.len();
    assert_eq!(state.cells.cell_verts.num_cells(), cells);
    let lines: Vec<usize> = (0..cells)
        .filter(|&c| state.cells.types[c] == CellType::Line)
        .collect();
    let triangles = cells - lines.len();
    assert!(triangles > 1000, "{triangles} zones");
    assert!(state
        .cells
        .types
        .iter()
        .all(|t| matches!(t, CellType::Line | CellType::Triangle)));
    assert_eq!(array(&state.data.point, "displacement").len(), 3 * points);
    for name in [
        "grain",
        "mineral",
        "sigma_xx_MPa",
        "sigma_yy_MPa",
        "sigma_xy_MPa",
        "crack_mode",
    ] {
        let v = array(&state.data.cell, name);
        assert_eq!(v.len(), cells, "{name}");
        assert!(v.iter().all(|x| x.is_finite()), "{name}");
    }
    // Each cracked contact once in the CSV, by its settled mode; in the grid, a line of it.
    let csv = std::fs::read_to_string(dir.join("permeability-cracks.csv")).unwrap();
    let mut by_mode = [0usize; 4];
    for row in csv.lines().skip(1) {
        let code = ["", "tensile", "shear", "mixed"]
            .iter()
            .position(|m| row.split(',').nth(2) == Some(m))
            .unwrap_or_else(|| panic!("mode of {row}"));
        by_mode[code] += 1;
    }
    let modes = array(&state.data.cell, "crack_mode");
    let mut in_grid = [0usize; 4];
    for &c in &lines {
        in_grid[modes[c] as usize] += 1;
    }
    assert_eq!(in_grid, by_mode);
    assert!(lines.len() > 50, "{} cracks", lines.len());
    assert!(modes
        .iter()
        .enumerate()
        .all(|(c, &m)| (m > 0.0) == lines.contains(&c)));

    let flow = read_vtu(&dir.join("permeability-flow.vtu"));
    let domains = flow.points.len() / 3;
    let pipes = flow.cells.types.len();
    assert!(flow.cells.types.iter().all(|t| *t == CellType::Line));
    let pressure = array(&flow.data.point, "pore_pressure_MPa");
    assert_eq!(pressure.len(), domains);
    let high = pressure.iter().cloned().fold(f64::MIN, f64::max);
    let low = pressure.iter().cloned().fold(f64::MAX, f64::min);
    assert!(low >= 0.0 && high > low, "pressures {low}..{high}");
    let apertures = array(&flow.data.cell, "aperture_um");
    assert_eq!(apertures.len(), pipes);
    assert!(apertures.iter().all(|a| *a > 0.0));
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
