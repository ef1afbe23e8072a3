//! Local re-meshing after voxel removal equals meshing the new volume from
//! scratch; the voxel <-> triangle maps stay consistent.

use voxframe::gpu::Exec;
use voxframe::mesh::marching_cubes::marching_cubes_cpu;
use voxframe::mesh::topology::{SurfaceMesh, SurfaceParams};
use voxframe::mesh::volume::McVolume;
use voxframe::voxel::{Material, VoxelGrid};

fn blob() -> VoxelGrid {
    // An ellipsoid with two labels, touching the grid's -x border.
    let dims = [29, 26, 23];
    let mut g = VoxelGrid::empty(dims, 0.01, [0.0; 3]);
    for i in 0..g.len() {
        let [x, y, z] = g.coords(i).map(|c| c as f64);
        let q =
            ((x - 10.0) / 13.0).powi(2) + ((y - 12.5) / 10.0).powi(2) + ((z - 11.0) / 9.0).powi(2);
        if q < 1.0 {
            g.set(i, Material::default(), if z < 11.0 { 1 } else { 2 });
        }
    }
    g
}

fn check_against_scratch(s: &SurfaceMesh, g: &VoxelGrid, smooth_field: bool, what: &str) {
    let fresh = marching_cubes_cpu(&McVolume::occupancy(g, smooth_field).unwrap()).unwrap();
    assert_eq!(
        s.volume,
        McVolume::occupancy(g, smooth_field).unwrap(),
        "{what}: field"
    );
    let (a, b) = (&s.rest, &fresh.mesh);
    assert_eq!(
        a.triangles.len(),
        b.triangles.len(),
        "{what}: triangle count"
    );
    assert_eq!(a.positions.len(), b.positions.len(), "{what}: vertex count");
    let (aa, ab) = (a.area(), b.area());
    eprintln!(
        "{what}: {} tris, area {aa:.6e} vs scratch {ab:.6e} (rel {:.1e})",
        a.triangles.len(),
        ((aa - ab) / ab).abs()
    );
    assert!(((aa - ab) / ab).abs() < 1e-6, "{what}: area {aa} vs {ab}");
    // Same triangle set, exactly (same CPU arithmetic).
    assert_eq!(
        a.canonical_triangles(),
        b.canonical_triangles(),
        "{what}: triangle set"
    );
    let cl = a.closure();
    assert!(cl.watertight(), "{what}: {cl:?}");
    assert_eq!(cl.unused_vertices, 0, "{what}");
    assert_eq!(a.duplicate_vertices(), 0, "{what}");
    // Labels follow their vertices.
    let mut la: Vec<([u32; 3], u32)> = a
        .positions
        .iter()
        .zip(&a.labels)
        .map(|(p, &l)| (p.map(f32::to_bits), l))
        .collect();
    let mut lb: Vec<([u32; 3], u32)> = b
        .positions
        .iter()
        .zip(&b.labels)
        .map(|(p, &l)| (p.map(f32::to_bits), l))
        .collect();
    la.sort_unstable();
    lb.sort_unstable();
    assert_eq!(la, lb, "{what}: labels");
    // Maps: topology index <-> grid index, voxel <-> triangles.
    assert_eq!(s.topo_to_grid.len(), g.material_count());
    for (t, &v) in s.topo_to_grid.iter().enumerate() {
        assert_eq!(s.grid_to_topo[v as usize], t as u32);
        assert!(g.is_material(v as usize));
    }
    for t in (0..a.triangles.len()).step_by(7) {
        let vox = s.triangle_voxels(t);
        assert!(
            !vox.is_empty(),
            "{what}: triangle {t} has no material voxel"
        );
        for v in vox {
            assert!(s.voxel_triangles(v).contains(&(t as u32)));
        }
    }
    assert_eq!(s.visual.len(), a.positions.len());
}

fn run(smooth_field: bool) {
    let mut g = blob();
    let params = SurfaceParams {
        smooth_field,
        ..Default::default()
    };
    let mut s = SurfaceMesh::build(&Exec::Cpu, &g, params).unwrap();
    check_against_scratch(&s, &g, smooth_field, "initial");
    let before_visual = s.visual.clone();
    let before_pos = s.rest.positions.clone();
    // A ball of voxels on the surface: a crater.
    let ball: Vec<usize> = (0..g.len())
        .filter(|&i| {
            let c = g.coords(i).map(|c| c as f64);
            (c[0] - 20.0).powi(2) + (c[1] - 12.0).powi(2) + (c[2] - 15.0).powi(2) < 25.0
        })
        .collect();
    for &i in &ball {
        g.clear(i);
    }
    let st = s.remove_voxels(&ball).unwrap();
    eprintln!("ball: {st:?}");
    assert!(st.removed_voxels > 0 && st.added_triangles > 0);
    check_against_scratch(&s, &g, smooth_field, "after ball");
    // Locality: vertices far from the ball keep their visual position.
    let far = |p: &[f32; 3]| {
        let c = p.map(|x| x as f64 / 0.01 - 0.5);
        (c[0] - 20.0).powi(2) + (c[1] - 12.0).powi(2) + (c[2] - 15.0).powi(2) > 100.0
    };
    let mut kept = 0;
    for (v, p) in s.rest.positions.iter().enumerate() {
        if far(p) {
            let old = before_pos
                .iter()
                .position(|q| q == p)
                .expect("far vertex kept");
            assert_eq!(s.visual[v], before_visual[old], "far vertex {v} moved");
            kept += 1;
        }
    }
    assert!(kept > 100);
    // A slab through the whole object: cuts it in two.
    let slab: Vec<usize> = (0..g.len())
        .filter(|&i| (9..12).contains(&g.coords(i)[0]))
        .collect();
    for &i in &slab {
        g.clear(i);
    }
    let st = s.remove_voxels(&slab).unwrap();
    eprintln!("slab: {st:?}");
    check_against_scratch(&s, &g, smooth_field, "after slab");
    assert_eq!(s.rest.closure().euler, 4, "two closed pieces");
    // Removing nothing new is a no-op; an out-of-grid voxel is an error.
    let n = s.rest.triangles.len();
    assert_eq!(s.remove_voxels(&slab).unwrap().removed_voxels, 0);
    assert_eq!(s.rest.triangles.len(), n);
    assert!(s.remove_voxels(&[g.len()]).is_err());
}

#[test]
fn local_remesh_equals_scratch_raw_field() {
    run(false);
}

#[test]
fn local_remesh_equals_scratch_smoothed_field() {
    run(true);
}
