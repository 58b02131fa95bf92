//! A private `XDG_RUNTIME_DIR` when the environment has none, so that the graphics stack
//! stays quiet: without one, libwayland-client, which the Vulkan stack probes for a Wayland
//! display (window-system support handme never uses), prints `error: XDG_RUNTIME_DIR is
//! invalid or not set in the environment.` on stderr, which a user reads as handme failing.
//!
//! The variable must be set before any wgpu call, and the crate forbids `unsafe` (which
//! `std::env::set_var` is), so handme re-executes itself once, as the same process (`exec`:
//! same pid, arguments, stdio and signals), with the variable set. The folder is
//! `$TMPDIR/handme-runtime-<uid>`, mode 0700, checked to be the user's own real folder;
//! nothing is ever written in it.

/// Re-executes handme with a private `XDG_RUNTIME_DIR` when none (or a relative path, which
/// libwayland also rejects) is set. Returns (and handme goes on as it is) when the variable
/// is fine, on other systems, or when no private folder can be had.
pub fn ensure() {
    #[cfg(target_os = "linux")]
    linux::ensure();
}

#[cfg(target_os = "linux")]
mod linux {
    use std::os::unix::fs::{DirBuilderExt, MetadataExt, PermissionsExt};
    use std::os::unix::process::CommandExt;
    use std::path::{Path, PathBuf};

    const VAR: &str = "XDG_RUNTIME_DIR";

    pub fn ensure() {
        let set = std::env::var_os(VAR).is_some_and(|v| Path::new(&v).is_absolute());
        if set {
            return;
        }
        let Some(dir) = private_dir() else { return };
        let Ok(exe) = std::env::current_exe() else {
            return;
        };
        let mut args = std::env::args_os();
        let arg0 = args.next().unwrap_or_else(|| exe.clone().into_os_string());
        // `exec` only returns when it failed: then handme runs on as it is.
        let _ = std::process::Command::new(&exe)
            .arg0(arg0)
            .args(args)
            .env(VAR, &dir)
            .exec();
    }

    /// `$TMPDIR/handme-runtime-<uid>`, created mode 0700, or `None` when it is not a real
    /// folder owned by this user that only they can enter.
    fn private_dir() -> Option<PathBuf> {
        let uid = std::fs::metadata("/proc/self").ok()?.uid();
        let dir = std::env::temp_dir().join(format!("handme-runtime-{uid}"));
        match std::fs::DirBuilder::new().mode(0o700).create(&dir) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
            Err(_) => return None,
        }
        let md = std::fs::symlink_metadata(&dir).ok()?;
        let private = md.is_dir() && md.uid() == uid && md.permissions().mode() & 0o077 == 0;
        (private && dir.is_absolute()).then_some(dir)
    }
}
