use std::path::{Path, PathBuf};

use crate::error::{ErgError, Result};

/// Resolves a URDF resource URI to a file path.
///
/// `package://NAME/rest` is looked up, in order, under each of `package_dirs` (as
/// `DIR/NAME/rest`, or `DIR/rest` when `DIR` is itself called `NAME`) and then in the
/// ancestors of `base_dir` (the URDF's folder) named `NAME`. This covers the
/// `share/example-robot-data/robots/...` layout of the example-robot-data wheel without
/// calling ROS tools. `file://` URIs and plain paths (relative to `base_dir`) are
/// accepted too.
///
/// # Returns
/// The path of an existing file, or an error naming the URI.
pub fn resolve_uri(uri: &str, base_dir: Option<&Path>, package_dirs: &[PathBuf]) -> Result<PathBuf> {
    let not_found = || ErgError::Io(format!("cannot resolve resource '{uri}'"));
    if let Some(rest) = uri.strip_prefix("package://") {
        let (name, rel) = rest.split_once('/').ok_or_else(not_found)?;
        let mut candidates: Vec<PathBuf> = Vec::new();
        for dir in package_dirs {
            candidates.push(dir.join(name).join(rel));
            if dir.file_name().is_some_and(|n| n == name) {
                candidates.push(dir.join(rel));
            }
        }
        if let Some(base) = base_dir {
            for anc in base.ancestors() {
                if anc.file_name().is_some_and(|n| n == name) {
                    candidates.push(anc.join(rel));
                }
                candidates.push(anc.join(name).join(rel));
            }
        }
        return candidates.into_iter().find(|p| p.is_file()).ok_or_else(not_found);
    }
    let path = PathBuf::from(uri.strip_prefix("file://").unwrap_or(uri));
    let path = match (path.is_relative(), base_dir) {
        (true, Some(base)) => base.join(path),
        _ => path,
    };
    if path.is_file() {
        Ok(path)
    } else {
        Err(not_found())
    }
}
