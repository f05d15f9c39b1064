//! What `chan` says, at the command line, about input it cannot use.

use std::process::Command;

const CASE: &str = "case small
dimensions 2
fluid water { density 1000 kg/m3  viscosity 1e-6 m2/s }
channel { segment { length 0.5 mm  gap 0.4 mm }  walls 3 layers }
periodic
force 0.01 m/s2
particles { spacing 2e-5 m }
time { end 0.01 s }
output { vtk off }
";

/// `--out` naming a file: said as such, before the run starts, and the file
/// is left as it was.
#[test]
fn out_that_is_a_file_is_named_as_such() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("c.chan"), CASE).unwrap();
    std::fs::write(dir.path().join("taken"), "keep me").unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_chan"))
        .args(["run", "c.chan", "--out", "taken", "--quiet"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("is a file, not a directory"), "{stderr}");
    assert!(!stderr.contains("File exists"), "{stderr}");
    assert_eq!(
        std::fs::read_to_string(dir.path().join("taken")).unwrap(),
        "keep me"
    );
}
