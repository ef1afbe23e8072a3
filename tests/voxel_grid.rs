//! Voxel map conventions and validation of bad values.

use voxframe::voxel::{Material, VoxelGrid};

fn one_voxel() -> VoxelGrid {
    let mut g = VoxelGrid::empty([4, 3, 5], 0.5, [1.0, 2.0, 3.0]);
    g.set(g.index(1, 2, 3), Material::default(), 7);
    g
}

#[test]
fn index_and_centre_conventions() {
    let g = one_voxel();
    let i = g.index(1, 2, 3);
    assert_eq!(i, 1 + 4 * (2 + 3 * 3));
    assert_eq!(g.coords(i), [1, 2, 3]);
    assert_eq!(g.centre(i), [1.75, 3.25, 4.75]);
    assert_eq!(g.voxel_at([1.75, 3.25, 4.75]), Some(i));
    assert_eq!(g.voxel_at([0.99, 3.0, 4.0]), None);
    assert!(g.validate().is_ok());
}

#[test]
fn bad_values_are_refused_in_one_line() {
    let i = one_voxel().index(1, 2, 3);
    let cases: Vec<(&str, Box<dyn Fn(&mut VoxelGrid)>)> = vec![
        ("Young", Box::new(move |g| g.young[i] = 0.0)),
        ("Young", Box::new(move |g| g.young[i] = f32::NAN)),
        ("Poisson", Box::new(move |g| g.poisson[i] = 0.5)),
        ("Poisson", Box::new(move |g| g.poisson[i] = -1.0)),
        ("density", Box::new(move |g| g.density[0] = f32::NAN)),
        ("no material", Box::new(move |g| g.clear(i))),
        ("values", Box::new(|g| g.label.pop().map(|_| ()).unwrap())),
        ("zero dimension", Box::new(|g| g.dims[1] = 0)),
        ("voxel size", Box::new(|g| g.spacing = -1.0)),
    ];
    for (what, f) in cases {
        let mut g = one_voxel();
        f(&mut g);
        let msg = g.validate().expect_err(what).to_string();
        assert!(msg.contains(what) && !msg.contains('\n'), "{what}: {msg}");
    }
}

#[test]
fn material_validation() {
    assert!(Material::default().validate().is_ok());
    for m in [
        Material {
            young: 0.0,
            ..Default::default()
        },
        Material {
            density: -1.0,
            ..Default::default()
        },
        Material {
            poisson: 0.5,
            ..Default::default()
        },
        Material {
            poisson: f64::NAN,
            ..Default::default()
        },
    ] {
        assert!(m.validate().is_err(), "{m:?}");
    }
}
