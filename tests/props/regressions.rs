//! Unit tests for the bugs the properties found, one per bug (the inputs are
//! also replayed from `tests/proptest-regressions/`).

use voxframe::scene::Scene;

/// A quoted TOML key holding a line break made a two-line error.
#[test]
fn key_with_a_line_break_gives_one_line() {
    let e = Scene::from_str("[volume]\n\"a\\nb\" = 0\n", "k.toml").unwrap_err();
    let s = e.to_string();
    assert!(!s.contains('\n'), "{s:?}");
    assert!(
        s.starts_with("k.toml:2: volume.a\\nb: unknown field"),
        "{s}"
    );
}

/// DimSize near usize::MAX overflowed (panicked) when padded by one voxel each side.
#[test]
fn huge_dimsize_is_refused_not_overflowed() {
    let dir = super::scratch("reg-dims");
    let head = dir.join("h.mhd");
    std::fs::write(
        &head,
        "DimSize = 1 18446744073709551615\nElementType = MET_UCHAR\nElementDataFile = d.raw\n",
    )
    .unwrap();
    std::fs::write(dir.join("d.raw"), []).unwrap();
    let scene = format!(
        "[volume]\nshape = \"file\"\nfile = {:?}\n",
        head.display().to_string()
    );
    let e = Scene::from_str(&scene, "m.toml")
        .unwrap()
        .build_grid()
        .unwrap_err();
    let s = e.to_string();
    assert!(
        s.starts_with("m.toml:3: volume.file:") && s.contains("max_voxels"),
        "{s}"
    );
}

/// A huge HeaderSize with a huge image overflowed the expected data length.
#[test]
fn huge_header_size_is_refused_not_overflowed() {
    let dir = super::scratch("reg-hs");
    let head = dir.join("h.mhd");
    std::fs::write(
        &head,
        "DimSize = 4294967296 4294967295\nElementType = MET_UCHAR\nHeaderSize = 9223372036854775807\nElementDataFile = d.raw\n",
    )
    .unwrap();
    std::fs::write(dir.join("d.raw"), [0u8; 4]).unwrap();
    let e = voxframe::voxel::mhd_read::read(&head)
        .unwrap_err()
        .to_string();
    assert!(e.contains("d.raw") && e.contains("truncated"), "{e}");
}

/// Scene files are read with a cap: `/dev/zero` is refused, not read forever.
#[test]
fn endless_scene_file_is_refused() {
    let e = Scene::from_file("/dev/zero").unwrap_err().to_string();
    assert!(e.starts_with("/dev/zero: larger than 16 MiB"), "{e}");
    let dir = super::scratch("reg-utf8");
    let p = dir.join("bin.toml");
    super::put(&p, &[0xff, 0xfe, b'\n']);
    let e = Scene::from_file(&p).unwrap_err().to_string();
    assert!(e.contains("bin.toml: not UTF-8"), "{e}");
}
