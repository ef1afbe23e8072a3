//! Every `.wgsl` under `shaders/` is parsed and validated by naga alone (no
//! adapter), after the include step (`voxframe::gpu::compose`) that the
//! pipelines run. The files are found by walking the folder, so none can
//! escape; every fragment under `shaders/include/` is registered and used.

use std::path::{Path, PathBuf};
use voxframe::gpu::compose::{compose, FRAGMENTS};

fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            walk(&p, out);
        } else if p.extension().is_some_and(|x| x == "wgsl") {
            out.push(p);
        }
    }
}

#[test]
fn every_shader_parses_and_validates() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders");
    let mut files = Vec::new();
    walk(&root, &mut files);
    assert!(
        !files.is_empty(),
        "no shader found under {}",
        root.display()
    );
    let include = root.join("include");
    let mut failures = Vec::new();
    let mut used = std::collections::BTreeSet::new();
    let mut kernels = 0;
    for f in &files {
        let raw = std::fs::read_to_string(f).unwrap();
        if f.starts_with(&include) {
            let name = f.file_stem().unwrap().to_str().unwrap();
            assert!(
                FRAGMENTS.iter().any(|(k, t)| *k == name && *t == raw),
                "{} is not registered in gpu::compose::FRAGMENTS",
                f.display()
            );
            continue;
        }
        kernels += 1;
        for line in raw.lines() {
            if let Some(n) = line.trim_start().strip_prefix("//#include ") {
                used.insert(n.trim().to_string());
            }
        }
        let src = match compose(&f.display().to_string(), &raw) {
            Ok(s) => s,
            Err(e) => {
                failures.push(e.to_string());
                continue;
            }
        };
        let module = match naga::front::wgsl::parse_str(&src) {
            Ok(m) => m,
            Err(e) => {
                failures.push(format!(
                    "{}: parse: {}",
                    f.display(),
                    e.emit_to_string(&src)
                ));
                continue;
            }
        };
        let mut v = naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::default(),
        );
        if let Err(e) = v.validate(&module) {
            failures.push(format!(
                "{}: validate: {}",
                f.display(),
                e.emit_to_string(&src)
            ));
        }
        assert!(
            module
                .entry_points
                .iter()
                .any(|ep| ep.stage == naga::ShaderStage::Compute)
                || module
                    .entry_points
                    .iter()
                    .any(|ep| ep.stage == naga::ShaderStage::Vertex),
            "{} has no entry point",
            f.display()
        );
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    // Fragments reached only through other fragments count as used.
    for (k, t) in FRAGMENTS {
        if used.contains(*k) {
            for line in t.lines() {
                if let Some(n) = line.trim_start().strip_prefix("//#include ") {
                    used.insert(n.trim().to_string());
                }
            }
        }
    }
    for (k, _) in FRAGMENTS {
        assert!(used.contains(*k), "fragment {k} is included by no kernel");
    }
    eprintln!(
        "validated {kernels} kernels with {} fragments",
        FRAGMENTS.len()
    );
}
