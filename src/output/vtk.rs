//! The final state as a VTK unstructured grid (.vtu, ASCII), readable by ParaView: the
//! grains' zones as triangles (grain, mineral, stress in MPa compression positive) and cracked
//! contacts as lines (mode). Points carry the displacement, so "Warp By Vector" magnifies the
//! deformation. The flow network likewise: domains as points, pipes as lines.
//!
//! Written by hand, as the design card advises: a few lines of XML that VTK 9 and meshio
//! read (tested through vtkio), where the one Rust VTK crate is a pre-release.

use crate::flow::network::FlowNetwork;
use crate::flow::PressureField;
use crate::model::contact_law::CrackMode;
use crate::model::mesh::NODE_DOF;
use crate::model::Contact;
use crate::solver::Solver;
use crate::specimen::geometry::Vec2;
use std::fmt::Write;

const VTK_LINE: u8 = 3;
const VTK_TRIANGLE: u8 = 5;

/// One data array of a grid, its values formatted: one per point or cell, or
/// `components` per point.
struct Array {
    name: &'static str,
    kind: &'static str,
    components: Option<usize>,
    values: Vec<String>,
}

impl Array {
    fn scalars(name: &'static str, kind: &'static str, values: Vec<String>) -> Self {
        Array {
            name,
            kind,
            components: None,
            values,
        }
    }
}

/// The point or the cell data of a grid: the attribute that names its active array
/// (`Vectors="displacement"`), and its arrays.
struct Data {
    active: String,
    arrays: Vec<Array>,
}

/// An unstructured grid in the plane: points, cells (their points and VTK type) and data.
/// Cells as (point ids, VTK cell type).
type Cells = Vec<(Vec<usize>, u8)>;

struct Grid {
    points: Vec<Vec2>,
    point_data: Data,
    cells: Cells,
    cell_data: Data,
}

impl Grid {
    fn to_vtu(&self) -> String {
        let mut s = String::new();
        s.push_str("<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"0.1\" byte_order=\"LittleEndian\">\n<UnstructuredGrid>\n");
        let _ = writeln!(
            s,
            "<Piece NumberOfPoints=\"{}\" NumberOfCells=\"{}\">",
            self.points.len(),
            self.cells.len()
        );
        s.push_str(
            "<Points>\n<DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">\n",
        );
        for p in &self.points {
            let _ = writeln!(s, "{:e} {:e} 0", p.x, p.y);
        }
        s.push_str("</DataArray>\n</Points>\n");
        write_data(&mut s, "PointData", &self.point_data);
        s.push_str("<Cells>\n<DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">\n");
        for (ids, _) in &self.cells {
            let line: Vec<String> = ids.iter().map(|i| i.to_string()).collect();
            let _ = writeln!(s, "{}", line.join(" "));
        }
        s.push_str("</DataArray>\n<DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">\n");
        let mut off = 0;
        for (ids, _) in &self.cells {
            off += ids.len();
            let _ = writeln!(s, "{off}");
        }
        s.push_str("</DataArray>\n<DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">\n");
        for (_, t) in &self.cells {
            let _ = writeln!(s, "{t}");
        }
        s.push_str("</DataArray>\n</Cells>\n");
        write_data(&mut s, "CellData", &self.cell_data);
        s.push_str("</Piece>\n</UnstructuredGrid>\n</VTKFile>\n");
        s
    }
}

fn write_data(s: &mut String, element: &str, data: &Data) {
    let _ = writeln!(s, "<{element} {}>", data.active);
    for a in &data.arrays {
        let components = a
            .components
            .map_or(String::new(), |n| format!(" NumberOfComponents=\"{n}\""));
        let _ = writeln!(
            s,
            "<DataArray type=\"{}\" Name=\"{}\"{components} format=\"ascii\">",
            a.kind, a.name
        );
        for v in &a.values {
            let _ = writeln!(s, "{v}");
        }
        s.push_str("</DataArray>\n");
    }
    let _ = writeln!(s, "</{element}>");
}

pub fn final_state(solver: &Solver) -> String {
    let (points, cells, cracked) = zones_and_cracks(solver);
    Grid {
        points: points.iter().map(|(p, u)| *p + *u).collect(),
        point_data: Data {
            active: "Vectors=\"displacement\"".into(),
            arrays: vec![Array {
                name: "displacement",
                kind: "Float64",
                components: Some(3),
                values: points
                    .iter()
                    .map(|(_, u)| format!("{:e} {:e} 0", u.x, u.y))
                    .collect(),
            }],
        },
        cells,
        cell_data: Data {
            active: "Scalars=\"mineral\"".into(),
            arrays: cell_arrays(solver, &cracked),
        },
    }
    .to_vtu()
}

/// The zones' nodes and triangles, then each cracked contact as a line with its own two end
/// points: (point, displacement) pairs, cells, and the cracked contacts in cell order.
fn zones_and_cracks(solver: &Solver) -> (Vec<(Vec2, Vec2)>, Cells, Vec<&Contact>) {
    let model = &solver.model;
    let mesh = &model.mesh;
    let mut points: Vec<(Vec2, Vec2)> = mesh
        .nodes
        .iter()
        .enumerate()
        .map(|(n, &x)| {
            let o = n * NODE_DOF;
            (x, Vec2::new(solver.u[o], solver.u[o + 1]))
        })
        .collect();
    let mut cells: Cells = mesh
        .zones
        .nodes
        .iter()
        .map(|z| (z.iter().map(|&n| n as usize).collect(), VTK_TRIANGLE))
        .collect();
    let cracked: Vec<&Contact> = model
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
    (points, cells, cracked)
}

/// Cell arrays over zones first, then cracks (each array covers every cell): grain, mineral
/// and stress on the zones, the crack mode on the cracks.
fn cell_arrays(solver: &Solver, cracked: &[&Contact]) -> Vec<Array> {
    let model = &solver.model;
    let zones = &model.mesh.zones;
    let zone_then = |f: &dyn Fn(usize) -> String, crack: &dyn Fn(usize) -> String| {
        (0..zones.nodes.len())
            .map(f)
            .chain((0..cracked.len()).map(crack))
            .collect::<Vec<_>>()
    };
    let grains = &model.specimen.grains;
    let grain = |z: usize| zones.grain[z] as usize;
    let mut arrays = vec![
        Array::scalars(
            "grain",
            "Int32",
            zone_then(&|z| grain(z).to_string(), &|_| "-1".into()),
        ),
        Array::scalars(
            "mineral",
            "Int32",
            zone_then(&|z| (grains[grain(z)].mineral as i32).to_string(), &|_| {
                "-1".into()
            }),
        ),
    ];
    let stress = |z: usize, k: usize| {
        let s = model.elasticity[grain(z)].stress(zones.strain(z, &solver.u));
        format!("{:.4}", -s[k] / 1e6)
    };
    for (k, name) in ["sigma_xx_MPa", "sigma_yy_MPa", "sigma_xy_MPa"]
        .into_iter()
        .enumerate()
    {
        let values = zone_then(&|z| stress(z, k), &|_| "0".into());
        arrays.push(Array::scalars(name, "Float64", values));
    }
    let mode_code = |m: CrackMode| match m {
        CrackMode::Intact => 0,
        CrackMode::Tensile => 1,
        CrackMode::Shear => 2,
        CrackMode::Mixed => 3,
    };
    arrays.push(Array::scalars(
        "crack_mode",
        "Int32",
        zone_then(&|_| "0".into(), &|c| mode_code(cracked[c].mode).to_string()),
    ));
    arrays
}

/// The flow network as a VTK unstructured grid: domains as points (pore pressure, MPa), pipes
/// as lines (hydraulic aperture, µm).
pub fn flow_network(net: &FlowNetwork, field: &PressureField) -> String {
    let pressure = field.nodes.iter().map(|p| format!("{:.6}", p / 1e6));
    let aperture = field.apertures.iter().map(|a| format!("{:.6}", a * 1e6));
    Grid {
        points: net.nodes.clone(),
        point_data: Data {
            active: "Scalars=\"pore_pressure_MPa\"".into(),
            arrays: vec![Array::scalars(
                "pore_pressure_MPa",
                "Float64",
                pressure.collect(),
            )],
        },
        cells: net
            .pipes
            .iter()
            .map(|p| (vec![p.a, p.b], VTK_LINE))
            .collect(),
        cell_data: Data {
            active: "Scalars=\"aperture_um\"".into(),
            arrays: vec![Array::scalars("aperture_um", "Float64", aperture.collect())],
        },
    }
    .to_vtu()
}
