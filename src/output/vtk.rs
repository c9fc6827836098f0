//! The final state as a VTK unstructured grid (.vtu, ASCII), readable by ParaView: the
//! grains' zones as triangles (grain, mineral, stress in MPa compression positive) and cracked
//! contacts as lines (mode). Points carry the displacement, so "Warp By Vector" magnifies the
//! deformation.

use crate::flow::network::FlowNetwork;
use crate::flow::PressureField;
use crate::model::contact_law::CrackMode;
use crate::model::mesh::NODE_DOF;
use crate::solver::Solver;
use crate::specimen::geometry::Vec2;
use std::fmt::Write;

const VTK_LINE: u8 = 3;
const VTK_TRIANGLE: u8 = 5;

pub fn final_state(solver: &Solver) -> String {
    let model = &solver.model;
    let mesh = &model.mesh;
    let zones = &mesh.zones;
    let mut points: Vec<(Vec2, Vec2)> = mesh
        .nodes
        .iter()
        .enumerate()
        .map(|(n, &x)| {
            let o = n * NODE_DOF;
            (x, Vec2::new(solver.u[o], solver.u[o + 1]))
        })
        .collect();
    let mut cells: Vec<(Vec<usize>, u8)> = zones
        .nodes
        .iter()
        .map(|z| (z.iter().map(|&n| n as usize).collect(), VTK_TRIANGLE))
        .collect();
    let cracked: Vec<_> = model
        .contacts
        .iter()
        .filter(|c| c.mode != CrackMode::Intact)
        .collect();
    for c in &cracked {
        let mut ids = Vec::new();
        for p in [c.p0, c.p1] {
            points.push((p, mesh.anchor(c.a, p).displacement(&solver.u)));
            ids.push(points.len() - 1);
        }
        cells.push((ids, VTK_LINE));
    }

    let mut s = String::new();
    s.push_str("<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"0.1\" byte_order=\"LittleEndian\">\n<UnstructuredGrid>\n");
    let _ = writeln!(
        s,
        "<Piece NumberOfPoints=\"{}\" NumberOfCells=\"{}\">",
        points.len(),
        cells.len()
    );
    s.push_str(
        "<Points>\n<DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">\n",
    );
    for (p, u) in &points {
        let _ = writeln!(s, "{:e} {:e} 0", p.x + u.x, p.y + u.y);
    }
    s.push_str("</DataArray>\n</Points>\n<PointData Vectors=\"displacement\">\n");
    s.push_str("<DataArray type=\"Float64\" Name=\"displacement\" NumberOfComponents=\"3\" format=\"ascii\">\n");
    for (_, u) in &points {
        let _ = writeln!(s, "{:e} {:e} 0", u.x, u.y);
    }
    s.push_str("</DataArray>\n</PointData>\n<Cells>\n<DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">\n");
    for (ids, _) in &cells {
        let line: Vec<String> = ids.iter().map(|i| i.to_string()).collect();
        let _ = writeln!(s, "{}", line.join(" "));
    }
    s.push_str("</DataArray>\n<DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">\n");
    let mut off = 0;
    for (ids, _) in &cells {
        off += ids.len();
        let _ = writeln!(s, "{off}");
    }
    s.push_str("</DataArray>\n<DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">\n");
    for (_, t) in &cells {
        let _ = writeln!(s, "{t}");
    }
    s.push_str("</DataArray>\n</Cells>\n<CellData Scalars=\"mineral\">\n");

    // Cell arrays: zones first, then cracks; each array covers every cell.
    let mut array = |name: &str, kind: &str, values: Vec<String>| {
        let _ = writeln!(
            s,
            "<DataArray type=\"{kind}\" Name=\"{name}\" format=\"ascii\">"
        );
        for v in values {
            let _ = writeln!(s, "{v}");
        }
        s.push_str("</DataArray>\n");
    };
    let n_cracks = cracked.len();
    let zone_then = |f: &dyn Fn(usize) -> String, crack: &dyn Fn(usize) -> String| {
        (0..zones.nodes.len())
            .map(f)
            .chain((0..n_cracks).map(crack))
            .collect::<Vec<_>>()
    };
    let grains = &model.specimen.grains;
    let grain = |z: usize| zones.grain[z] as usize;
    array(
        "grain",
        "Int32",
        zone_then(&|z| grain(z).to_string(), &|_| "-1".into()),
    );
    array(
        "mineral",
        "Int32",
        zone_then(&|z| (grains[grain(z)].mineral as i32).to_string(), &|_| {
            "-1".into()
        }),
    );
    let stress = |z: usize, k: usize| {
        let s = model.elasticity[grain(z)].stress(zones.strain(z, &solver.u));
        format!("{:.4}", -s[k] / 1e6)
    };
    for (k, name) in ["sigma_xx_MPa", "sigma_yy_MPa", "sigma_xy_MPa"]
        .iter()
        .enumerate()
    {
        array(
            name,
            "Float64",
            zone_then(&|z| stress(z, k), &|_| "0".into()),
        );
    }
    let mode_code = |m: CrackMode| match m {
        CrackMode::Intact => 0,
        CrackMode::Tensile => 1,
        CrackMode::Shear => 2,
        CrackMode::Mixed => 3,
    };
    array(
        "crack_mode",
        "Int32",
        zone_then(&|_| "0".into(), &|c| mode_code(cracked[c].mode).to_string()),
    );
    s.push_str("</CellData>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>\n");
    s
}

/// The flow network as a VTK unstructured grid: domains as points (pore pressure, MPa), pipes
/// as lines (hydraulic aperture, µm).
pub fn flow_network(net: &FlowNetwork, field: &PressureField) -> String {
    let mut s = String::new();
    s.push_str("<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"0.1\" byte_order=\"LittleEndian\">\n<UnstructuredGrid>\n");
    let _ = writeln!(
        s,
        "<Piece NumberOfPoints=\"{}\" NumberOfCells=\"{}\">",
        net.nodes.len(),
        net.pipes.len()
    );
    s.push_str(
        "<Points>\n<DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">\n",
    );
    for p in &net.nodes {
        let _ = writeln!(s, "{:e} {:e} 0", p.x, p.y);
    }
    s.push_str("</DataArray>\n</Points>\n<PointData Scalars=\"pore_pressure_MPa\">\n<DataArray type=\"Float64\" Name=\"pore_pressure_MPa\" format=\"ascii\">\n");
    for p in &field.nodes {
        let _ = writeln!(s, "{:.6}", p / 1e6);
    }
    s.push_str("</DataArray>\n</PointData>\n<Cells>\n<DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">\n");
    for p in &net.pipes {
        let _ = writeln!(s, "{} {}", p.a, p.b);
    }
    s.push_str("</DataArray>\n<DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">\n");
    for k in 0..net.pipes.len() {
        let _ = writeln!(s, "{}", 2 * (k + 1));
    }
    s.push_str("</DataArray>\n<DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">\n");
    for _ in &net.pipes {
        let _ = writeln!(s, "{VTK_LINE}");
    }
    s.push_str("</DataArray>\n</Cells>\n<CellData Scalars=\"aperture_um\">\n<DataArray type=\"Float64\" Name=\"aperture_um\" format=\"ascii\">\n");
    for a in &field.apertures {
        let _ = writeln!(s, "{:.6}", a * 1e6);
    }
    s.push_str("</DataArray>\n</CellData>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>\n");
    s
}
