//! Helpers shared by the integration tests.

use std::path::PathBuf;

/// The project root (where Cargo.toml is).
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// `../shared` beside the project, or `None` (with a message on stderr) when it is absent, so
/// that tests needing third-party data skip cleanly.
pub fn shared() -> Option<PathBuf> {
    let p = root().join("..").join("shared");
    if p.join("assets").is_dir() {
        Some(p)
    } else {
        eprintln!("skipping: ../shared/assets is absent (third-party test data)");
        None
    }
}

/// Runs the `handme` binary in the project root: exit code, stdout parsed as JSON (`Null`
/// when it is not JSON) and stderr.
pub fn handme(args: &[&str]) -> (i32, serde_json::Value, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_handme"))
        .args(args)
        .current_dir(root())
        .output()
        .expect("the handme binary runs");
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    let json = serde_json::from_str(stdout.trim()).unwrap_or(serde_json::Value::Null);
    (out.status.code().unwrap_or(-1), json, stderr)
}
