//! `mesh_<step>.vtu`: the simulated hexahedra of a hexfem model, with nodal
//! displacement and each element's von Mises stress (corotational small strain
//! at its centre, Lamé parameters averaged over its voxels).

use super::{array, f32s, head, write};
use crate::error::Result;
use crate::fem::hex::{centre_gradient, polar_rotation, M3};
use crate::fem::HexModel;
use std::fmt::Write as _;
use std::path::Path;

/// VTK_HEXAHEDRON corner order from voxframe's `k = kx + 2 ky + 4 kz`.
const VTK_ORDER: [usize; 8] = [0, 1, 3, 2, 4, 5, 7, 6];

/// Von Mises stress of element `e`: σ = λ tr(ε) I + 2 μ ε with
/// ε = sym(Rᵀ F) − I, R the polar rotation of the centre gradient F.
pub fn von_mises(m: &HexModel, e: usize) -> f64 {
    let el = &m.topology().elements[e];
    let x: [[f64; 3]; 8] = std::array::from_fn(|k| {
        let n = el.nodes[k] as usize;
        [0, 1, 2].map(|a| m.rest[n][a] + m.u[3 * n + a])
    });
    let f = centre_gradient(&x, m.size);
    let r = polar_rotation(&f);
    let mut rf: M3 = [0.0; 9];
    for i in 0..3 {
        for j in 0..3 {
            rf[i * 3 + j] = (0..3).map(|k| r[k * 3 + i] * f[k * 3 + j]).sum();
        }
    }
    let eps =
        |i: usize, j: usize| 0.5 * (rf[i * 3 + j] + rf[j * 3 + i]) - f64::from(u8::from(i == j));
    let voxels = &el.voxels;
    let mean =
        |v: &[f64]| voxels.iter().map(|&i| v[i as usize]).sum::<f64>() / voxels.len().max(1) as f64;
    let (lambda, mu) = (mean(&m.material.lambda), mean(&m.material.mu));
    let tr = eps(0, 0) + eps(1, 1) + eps(2, 2);
    let s = |i: usize, j: usize| 2.0 * mu * eps(i, j) + if i == j { lambda * tr } else { 0.0 };
    let (xx, yy, zz) = (s(0, 0), s(1, 1), s(2, 2));
    let shear = s(0, 1).powi(2) + s(1, 2).powi(2) + s(2, 0).powi(2);
    (0.5 * ((xx - yy).powi(2) + (yy - zz).powi(2) + (zz - xx).powi(2)) + 3.0 * shear).sqrt()
}

/// Writes the model's current state (host `u`, after `sync`) as an UnstructuredGrid.
pub fn write_vtu(path: &Path, m: &HexModel) -> Result<()> {
    let top = m.topology();
    let (np, ne) = (m.rest.len(), top.elements.len());
    let mut s = head("UnstructuredGrid");
    let _ = write!(
        s,
        "<UnstructuredGrid>\n<Piece NumberOfPoints=\"{np}\" NumberOfCells=\"{ne}\">\n<PointData>\n"
    );
    let disp: Vec<f32> = m.u.iter().map(|&v| v as f32).collect();
    array(&mut s, "Float32", "displacement", 3, &f32s(&disp));
    s.push_str("</PointData>\n<CellData>\n");
    let vm: Vec<f32> = (0..ne).map(|e| von_mises(m, e) as f32).collect();
    array(&mut s, "Float32", "von_mises", 1, &f32s(&vm));
    s.push_str("</CellData>\n<Points>\n");
    let pos: Vec<f32> = m.rest.iter().flatten().map(|&v| v as f32).collect();
    array(&mut s, "Float32", "Points", 3, &f32s(&pos));
    s.push_str("</Points>\n<Cells>\n");
    let conn: Vec<u32> = top
        .elements
        .iter()
        .flat_map(|e| VTK_ORDER.map(|k| e.nodes[k]))
        .collect();
    array(&mut s, "Int64", "connectivity", 1, &conn);
    let offs: Vec<usize> = (1..=ne).map(|e| 8 * e).collect();
    array(&mut s, "Int64", "offsets", 1, &offs);
    array(&mut s, "UInt8", "types", 1, &vec![12u8; ne]);
    s.push_str("</Cells>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>\n");
    write(path, s)
}
