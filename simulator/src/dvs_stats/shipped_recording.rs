//! Finds `test_data.aedat4`, the DAVIS346 recording that ships in the source of the `aedat`
//! crate, without needing network access or crates for other platforms:
//!
//! 1. the `aedat` version is read from the workspace's `Cargo.lock` (searched from the
//!    current directory upwards, then in the workspace this binary was built from), and the
//!    file looked for in Cargo's unpacked sources, `$CARGO_HOME/registry/src/*/aedat-<v>/`;
//! 2. failing that (vendored sources, another registry layout), `cargo metadata --offline
//!    --filter-platform <host>` is asked where the crate is; the host filter keeps it from
//!    needing crates of other platforms, which an offline registry does not hold.

use std::path::{Path, PathBuf};

/// The file's name in the crate.
const FILE_NAME: &str = "test_data.aedat4";

/// The recording, looked for from `start_dir` (normally the current directory).
pub fn shipped_recording(start_dir: &Path) -> Result<PathBuf, String> {
    let built_from = Path::new(env!("CARGO_MANIFEST_DIR")).parent().map(Path::to_path_buf);
    let dirs: Vec<PathBuf> = std::iter::once(start_dir.to_path_buf()).chain(built_from).collect();
    locate(&dirs, &cargo_home())
}

/// `$CARGO_HOME`, or `~/.cargo`.
fn cargo_home() -> PathBuf {
    if let Some(h) = std::env::var_os("CARGO_HOME") {
        return PathBuf::from(h);
    }
    let home = std::env::var_os("HOME").or_else(|| std::env::var_os("USERPROFILE")).unwrap_or_default();
    PathBuf::from(home).join(".cargo")
}

/// Looks from each of `dirs` in turn, with the registry under `cargo_home`.
pub fn locate(dirs: &[PathBuf], cargo_home: &Path) -> Result<PathBuf, String> {
    let mut tried = Vec::new();
    let lock = dirs.iter().flat_map(|d| d.ancestors()).map(|d| d.join("Cargo.lock")).find(|l| l.is_file());
    let versions = match &lock {
        Some(l) => aedat_versions(&std::fs::read_to_string(l).unwrap_or_default()),
        None => Vec::new(),
    };
    match (&lock, versions.is_empty()) {
        (None, _) => tried.push("no Cargo.lock found".to_owned()),
        (Some(l), true) => tried.push(format!("{} has no aedat package", l.display())),
        (Some(_), false) => {
            for v in &versions {
                if let Some(p) = in_registry(cargo_home, v) {
                    return Ok(p);
                }
                tried.push(format!("not in {}/registry/src/*/aedat-{v}/", cargo_home.display()));
            }
        }
    }
    let workspace = lock.as_deref().and_then(Path::parent).unwrap_or(&dirs[0]);
    match from_cargo_metadata(workspace) {
        Ok(p) => Ok(p),
        Err(e) => {
            tried.push(e);
            Err(format!(
                "the aedat crate's {FILE_NAME} was not found ({}); run `cargo fetch` in the \
                 workspace, or pass a recording with --aedat PATH",
                tried.join("; ")
            ))
        }
    }
}

/// Versions of the `aedat` packages in a `Cargo.lock`.
pub fn aedat_versions(lock: &str) -> Vec<String> {
    let Ok(t) = lock.parse::<toml::Table>() else { return Vec::new() };
    t.get("package")
        .and_then(|p| p.as_array())
        .into_iter()
        .flatten()
        .filter(|p| p.get("name").and_then(|n| n.as_str()) == Some("aedat"))
        .filter_map(|p| p.get("version").and_then(|v| v.as_str()).map(str::to_owned))
        .collect()
}

/// `cargo_home/registry/src/<any index>/aedat-<version>/test_data.aedat4`, if present.
pub fn in_registry(cargo_home: &Path, version: &str) -> Option<PathBuf> {
    let mut found: Vec<PathBuf> = std::fs::read_dir(cargo_home.join("registry").join("src"))
        .ok()?
        .filter_map(Result::ok)
        .map(|index| index.path().join(format!("aedat-{version}")).join(FILE_NAME))
        .filter(|p| p.is_file())
        .collect();
    found.sort();
    found.into_iter().next()
}

/// The host's target triple, from `rustc -vV`.
fn host_triple() -> Result<String, String> {
    let rustc = std::env::var_os("RUSTC").unwrap_or_else(|| "rustc".into());
    let out = std::process::Command::new(rustc)
        .arg("-vV")
        .output()
        .map_err(|e| format!("running rustc -vV: {e}"))?;
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .find_map(|l| l.strip_prefix("host: "))
        .map(|h| h.trim().to_owned())
        .ok_or_else(|| "rustc -vV printed no host".to_owned())
}

/// Asks `cargo metadata` (run in `workspace`) where the `aedat` crate's manifest is.
fn from_cargo_metadata(workspace: &Path) -> Result<PathBuf, String> {
    let host = host_triple()?;
    let out = std::process::Command::new(std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into()))
        .args(["metadata", "--format-version", "1", "--offline", "--filter-platform", &host])
        .current_dir(workspace)
        .output()
        .map_err(|e| format!("running cargo metadata: {e}"))?;
    if !out.status.success() {
        return Err(format!("cargo metadata failed: {}", String::from_utf8_lossy(&out.stderr).trim()));
    }
    let meta: serde_json::Value =
        serde_json::from_slice(&out.stdout).map_err(|e| format!("cargo metadata output: {e}"))?;
    let manifest = meta["packages"]
        .as_array()
        .into_iter()
        .flatten()
        .find(|p| p["name"] == "aedat")
        .and_then(|p| p["manifest_path"].as_str())
        .ok_or("cargo metadata lists no aedat package")?;
    let file = Path::new(manifest).with_file_name(FILE_NAME);
    if file.is_file() { Ok(file) } else { Err(format!("{} does not exist", file.display())) }
}

#[cfg(test)]
mod tests {
    use super::*;

    const LOCK: &str = "version = 4\n\n[[package]]\nname = \"aedat\"\nversion = \"9.8.7\"\n\n\
                        [[package]]\nname = \"other\"\nversion = \"1.0.0\"\n";

    #[test]
    fn the_version_comes_from_the_lock_file() {
        assert_eq!(aedat_versions(LOCK), ["9.8.7"]);
        assert!(aedat_versions("[[package]]\nname = \"other\"\nversion = \"1\"\n").is_empty());
        assert!(aedat_versions("not toml [[").is_empty());
    }

    /// A registry that holds only what one platform needs, and no cargo to ask: the file is
    /// still found, from the lock file and the registry's layout alone.
    #[test]
    fn the_recording_is_found_in_the_registry_sources_without_cargo() {
        let dir = tempfile::tempdir().unwrap();
        let ws = dir.path().join("ws");
        let sub = ws.join("tests");
        std::fs::create_dir_all(&sub).unwrap();
        std::fs::write(ws.join("Cargo.lock"), LOCK).unwrap();
        let home = dir.path().join("cargo");
        let crate_dir = home.join("registry/src/index.example.org-0123456789abcdef/aedat-9.8.7");
        std::fs::create_dir_all(&crate_dir).unwrap();
        std::fs::create_dir_all(home.join("registry/src/other-index/aedat-1.0.0")).unwrap();
        std::fs::write(crate_dir.join(FILE_NAME), b"x").unwrap();
        assert_eq!(locate(&[sub], &home), Ok(crate_dir.join(FILE_NAME)));
    }

    #[test]
    fn when_nothing_is_found_the_error_says_how_to_pass_a_file() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("Cargo.lock"), LOCK).unwrap();
        let e = locate(&[dir.path().to_path_buf()], &dir.path().join("no-cargo-home")).unwrap_err();
        assert!(e.contains("--aedat PATH"), "{e}");
        assert!(e.contains("registry/src/*/aedat-9.8.7/"), "{e}");
        assert!(e.contains("cargo metadata"), "{e}");
    }

    /// The fallback, on this workspace: `cargo metadata` limited to the host platform.
    #[test]
    fn cargo_metadata_for_the_host_finds_the_shipped_file() {
        let ws = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
        let p = from_cargo_metadata(ws).unwrap();
        assert!(p.ends_with(FILE_NAME) && p.parent().unwrap().ends_with("aedat-1.3.3"), "{}", p.display());
    }

    #[test]
    fn the_host_triple_is_known() {
        let host = host_triple().unwrap();
        assert!(host.split('-').count() >= 3, "{host}");
    }
}
