//! A small include step for WGSL, so kernels share helpers instead of copies.
//!
//! A kernel line `//#include NAME` is replaced by the fragment
//! `shaders/include/NAME.wgsl` (fragments may include others; each is pasted
//! once, at its first include). The directive is a WGSL comment, so editors
//! and formatters read the file as WGSL. Composition runs where the pipeline
//! is built ([`crate::gpu::Gpu::pipeline`]) and in `tests/shaders_validate.rs`,
//! which validates every composed kernel with naga; a fragment may rely on
//! names its includer declares (documented at the fragment's top).
//!
//! ```
//! use voxframe::gpu::compose::compose;
//! let k = "//#include mat3\nfn f(a: mat3x3<f32>) -> f32 { return tr3(sym(a)); }\n";
//! let out = compose("doc", k).unwrap();
//! assert!(out.contains("fn tr3(") && out.contains("fn f("));
//! assert!(compose("doc", "//#include nothing_here\n").is_err());
//! ```

use crate::error::{Error, Result};

macro_rules! fragment {
    ($name:literal) => {
        include_str!(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/shaders/include/",
            $name,
            ".wgsl"
        ))
    };
}

/// The fragments under `shaders/include/`, by name.
pub const FRAGMENTS: &[(&str, &str)] = &[
    ("mat3", fragment!("mat3")),
    ("quat", fragment!("quat")),
    ("frame_strain", fragment!("frame_strain")),
    ("hex_nodes", fragment!("hex_nodes")),
];

const DIRECTIVE: &str = "//#include ";

/// `wgsl` with its includes pasted in (`name` names it in errors).
pub fn compose(name: &str, wgsl: &str) -> Result<String> {
    let mut out = String::with_capacity(wgsl.len() + 4096);
    let mut done = Vec::new();
    paste(name, wgsl, &mut done, &mut out)?;
    Ok(out)
}

fn paste(name: &str, wgsl: &str, done: &mut Vec<&'static str>, out: &mut String) -> Result<()> {
    for line in wgsl.lines() {
        let Some(inc) = line.trim_start().strip_prefix(DIRECTIVE) else {
            out.push_str(line);
            out.push('\n');
            continue;
        };
        let inc = inc.trim();
        let Some(&(key, text)) = FRAGMENTS.iter().find(|(k, _)| *k == inc) else {
            return Err(Error::Gpu(format!(
                "{name}: unknown WGSL include '{inc}' (shaders/include/{inc}.wgsl is not registered)"
            )));
        };
        if done.contains(&key) {
            continue;
        }
        done.push(key);
        out.push_str(&format!("// ---- include {key} ----\n"));
        paste(key, text, done, out)?;
        out.push_str(&format!("// ---- end include {key} ----\n"));
    }
    Ok(())
}
