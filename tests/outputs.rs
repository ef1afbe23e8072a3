//! Outputs that never corrupt (issue 18, item 3), by injecting faults that work
//! even as root (where a read-only mode does not stop writes): a regular file
//! where DIR should be, a directory in place of an output file, a path under a
//! regular file, an output that would replace an input, and a run killed
//! between steps; and, where mounting is allowed (root, as in CI), a full disk
//! and a read-only file system (small tmpfs mounts). Each fault gives one line
//! of error and leaves what was there.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_voxframe"));
    c.env("VOXFRAME_ALLOW_NO_GPU", "1");
    c
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("voxframe-out-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A tiny hexfem beam; `steps` dynamic steps, a surface every step.
fn scene(steps: usize, extra: &str) -> String {
    format!(
        "name = \"tiny\"\n[volume]\nshape = \"box\"\nsize = [0.04, 0.02, 0.02]\nvoxel = 0.01\n\
         [model]\nkind = \"hexfem\"\n[solver]\nmode = \"dynamic\"\nsteps = {steps}\nevery = 1\n\
         [[fixed]]\nbox = [[0.0, 0.0, 0.0], [0.01, 0.02, 0.02]]\n[[probe]]\nname = \"tip\"\n\
         point = [0.035, 0.01, 0.01]\n{extra}"
    )
}

/// Runs `voxframe run SCENE --out OUT --backend cpu`: (success, stderr).
fn run(scene: &Path, out: &Path) -> (bool, String) {
    let o = bin()
        .args(["run", scene.to_str().unwrap(), "--out"])
        .arg(out)
        .args(["--backend", "cpu"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr)
        .lines()
        .filter(|l| !l.contains("XDG_RUNTIME_DIR"))
        .collect::<Vec<_>>()
        .join("\n");
    (o.status.success(), err)
}

fn one_line_error(err: &str, what: &str) {
    assert_eq!(err.lines().count(), 1, "{what}: not one line: {err}");
    assert!(err.starts_with("voxframe: error: "), "{what}: {err}");
    assert!(
        !err.contains("panicked") && !err.contains("internal"),
        "{what}: {err}"
    );
}

/// Names in `dir` that are not hidden temporaries.
fn listing(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect();
    v.sort();
    v
}

#[test]
fn file_where_dir_should_be_is_one_line() {
    let d = tmp("file-dir");
    std::fs::write(d.join("s.toml"), scene(2, "")).unwrap();
    let out = d.join("out");
    std::fs::write(&out, "precious").unwrap();
    let (ok, err) = run(&d.join("s.toml"), &out);
    assert!(!ok);
    one_line_error(&err, "file as DIR");
    assert!(err.contains("out"), "{err}");
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "precious");
    // A DIR under a regular file.
    let (ok, err) = run(&d.join("s.toml"), &out.join("sub"));
    assert!(!ok);
    one_line_error(&err, "DIR under a file");
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "precious");
}

#[test]
fn directory_in_place_of_report_keeps_everything_else() {
    let d = tmp("dir-report");
    std::fs::write(d.join("s.toml"), scene(2, "")).unwrap();
    let out = d.join("out");
    std::fs::create_dir_all(out.join("report.json")).unwrap();
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let (ok, err) = run(&d.join("s.toml"), &out);
    assert!(!ok);
    one_line_error(&err, "dir as report.json");
    assert!(err.contains("report.json"), "{err}");
    assert!(out.join("report.json").is_dir());
    assert_eq!(
        std::fs::read_to_string(out.join("notes.txt")).unwrap(),
        "mine"
    );
    // No temporary file is left behind by the failed write.
    assert!(
        !listing(&out).iter().any(|n| n.ends_with(".tmp")),
        "{:?}",
        listing(&out)
    );
}

#[test]
fn inputs_are_never_written() {
    let d = tmp("inputs");
    // The surface file is named like an output and lives in DIR.
    let mesh = "v 0 0 0\nv 0.04 0 0\nv 0 0.02 0\nv 0 0 0.02\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n";
    std::fs::write(d.join("surface_rest.obj"), mesh).unwrap();
    let text = scene(1, "[surface]\nfile = \"surface_rest.obj\"\n");
    std::fs::write(d.join("s.toml"), &text).unwrap();
    let (ok, err) = run(&d.join("s.toml"), &d);
    assert!(!ok, "an input was replaced");
    one_line_error(&err, "input as output");
    assert!(
        err.contains("surface_rest.obj") && err.contains("input"),
        "{err}"
    );
    assert_eq!(
        std::fs::read_to_string(d.join("surface_rest.obj")).unwrap(),
        mesh
    );
    assert_eq!(std::fs::read_to_string(d.join("s.toml")).unwrap(), text);
}

/// A read-only DIR: one line of error. Root writes through the mode, so the
/// case is checked only where the mode stops a probe write.
#[test]
fn read_only_dir_is_one_line_where_the_mode_holds() {
    use std::os::unix::fs::PermissionsExt;
    let d = tmp("ro");
    std::fs::write(d.join("s.toml"), scene(1, "")).unwrap();
    let out = d.join("out");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::set_permissions(&out, std::fs::Permissions::from_mode(0o555)).unwrap();
    if std::fs::write(out.join("probe"), "x").is_ok() {
        eprintln!("running as root: a read-only mode does not stop writes; case skipped");
        let _ = std::fs::remove_file(out.join("probe"));
    } else {
        let (ok, err) = run(&d.join("s.toml"), &out);
        assert!(!ok);
        one_line_error(&err, "read-only DIR");
        assert!(listing(&out).is_empty(), "{:?}", listing(&out));
    }
    std::fs::set_permissions(&out, std::fs::Permissions::from_mode(0o755)).unwrap();
}

#[test]
fn missing_parents_are_created() {
    let d = tmp("parents");
    std::fs::write(d.join("s.toml"), scene(1, "")).unwrap();
    let out = d.join("a").join("b").join("out");
    let (ok, err) = run(&d.join("s.toml"), &out);
    assert!(ok, "{err}");
    assert!(out.join("report.json").is_file());
}

/// Parses an OBJ completely: every face index names an existing vertex.
fn obj_is_complete(path: &Path) -> bool {
    let text = std::fs::read_to_string(path).unwrap();
    let m = voxframe::mesh::load::parse_obj(&text, "x").unwrap();
    !m.triangles.is_empty() && text.ends_with('\n')
}

#[test]
fn killed_run_leaves_previous_outputs_intact() {
    let d = tmp("kill");
    let out = d.join("out");
    std::fs::write(d.join("short.toml"), scene(2, "")).unwrap();
    let (ok, err) = run(&d.join("short.toml"), &out);
    assert!(ok, "{err}");
    let report = std::fs::read(out.join("report.json")).unwrap();
    let rest = std::fs::read(out.join("surface_rest.obj")).unwrap();
    // Many steps, a surface each: kill it once it is writing step surfaces.
    std::fs::write(d.join("long.toml"), scene(100_000, "")).unwrap();
    let mut child = bin()
        .args(["run", d.join("long.toml").to_str().unwrap(), "--out"])
        .arg(&out)
        .args(["--backend", "cpu"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t = Instant::now();
    while !out.join("surface_00003.obj").exists() {
        assert!(
            t.elapsed() < Duration::from_secs(120),
            "the long run never stepped"
        );
        assert!(
            child.try_wait().unwrap().is_none(),
            "the long run ended early"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    assert_eq!(std::fs::read(out.join("report.json")).unwrap(), report);
    let r: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(r["energy"].as_array().unwrap().len(), 2);
    // A temporary of a dead process is swept by the next run; other hidden files stay.
    let stale = out.join(".surface_rest.obj.999999999-0.tmp");
    std::fs::write(&stale, "partial").unwrap();
    std::fs::write(out.join(".keep.tmp"), "mine").unwrap();
    let (ok, err) = run(&d.join("short.toml"), &out);
    assert!(ok, "{err}");
    assert!(!stale.exists());
    assert!(out.join(".keep.tmp").exists());
    // The same scene, so the same rest surface; every surface there is whole.
    assert_eq!(std::fs::read(out.join("surface_rest.obj")).unwrap(), rest);
    for n in listing(&out) {
        if n.ends_with(".obj") && !n.starts_with('.') {
            assert!(obj_is_complete(&out.join(&n)), "{n} is partial");
        }
    }
}

/// The helper itself: a writer that fails halfway leaves the old file as it
/// was and no temporary behind; a directory at the target is refused.
#[test]
fn failed_write_keeps_the_old_file() {
    let d = tmp("helper");
    let p = d.join("report.json");
    voxframe::io::write_bytes(&p, b"{\"old\": true}").unwrap();
    let e = voxframe::io::write_atomic(&p, |w| {
        w.write_all(b"{\"new\": ")?;
        Err(std::io::Error::other("disk full"))
    })
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("report.json") && e.contains("disk full") && !e.contains('\n'),
        "{e}"
    );
    assert_eq!(std::fs::read(&p).unwrap(), b"{\"old\": true}");
    assert_eq!(listing(&d), vec!["report.json".to_string()]);
    std::fs::create_dir(d.join("sub")).unwrap();
    assert!(voxframe::io::write_bytes(&d.join("sub"), b"x").is_err());
}

/// A small tmpfs mounted at `dir` (`ro` for a read-only one): real ENOSPC and
/// EROFS faults, which hold for root too. `None` where mounting is not allowed
/// (an unprivileged developer machine); CI runs as root and mounts.
struct Mount(PathBuf);
impl Mount {
    fn tmpfs(dir: &Path, opts: &str) -> Option<Mount> {
        std::fs::create_dir_all(dir).unwrap();
        let ok = Command::new("mount")
            .args(["-t", "tmpfs", "-o", opts, "tmpfs"])
            .arg(dir)
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success());
        ok.then(|| Mount(dir.to_path_buf()))
    }
}
impl Drop for Mount {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).status();
    }
}

#[test]
fn disk_full_is_one_line_and_keeps_the_previous_report() {
    let d = tmp("full");
    std::fs::write(d.join("s.toml"), scene(3, "")).unwrap();
    // A previous run's outputs, on ordinary disk.
    let prev = d.join("prev");
    let (ok, err) = run(&d.join("s.toml"), &prev);
    assert!(ok, "{err}");
    let report = std::fs::read(prev.join("report.json")).unwrap();
    let out = d.join("out");
    // Room for the previous report and little more: the new run's surfaces
    // fill the disk.
    let size = report.len() + 12 * 1024;
    let Some(_m) = Mount::tmpfs(&out, &format!("size={size}")) else {
        eprintln!("cannot mount a tmpfs here (not root?): case skipped");
        return;
    };
    std::fs::write(out.join("report.json"), &report).unwrap();
    let (ok, err) = run(&d.join("s.toml"), &out);
    assert!(!ok, "the run fitted in {size} bytes");
    eprintln!("disk full: {err}");
    one_line_error(&err, "disk full");
    assert_eq!(std::fs::read(out.join("report.json")).unwrap(), report);
    // No temporaries left behind.
    assert!(
        listing(&out).iter().all(|f| !f.starts_with('.')),
        "{:?}",
        listing(&out)
    );
}

#[test]
fn read_only_mount_is_one_line_even_as_root() {
    let d = tmp("rofs");
    std::fs::write(d.join("s.toml"), scene(1, "")).unwrap();
    let out = d.join("out");
    let Some(_m) = Mount::tmpfs(&out, "ro,size=64k") else {
        eprintln!("cannot mount a tmpfs here (not root?): case skipped");
        return;
    };
    let (ok, err) = run(&d.join("s.toml"), &out);
    assert!(!ok);
    eprintln!("read-only mount: {err}");
    one_line_error(&err, "read-only DIR");
    assert!(listing(&out).is_empty(), "{:?}", listing(&out));
}
