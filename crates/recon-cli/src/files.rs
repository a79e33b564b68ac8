//! File-list helpers shared by the commands: per-view files in view order,
//! and refusing to write over the data a command reads.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};

/// The files of `dir` with one of `extensions`, in view order: every stem
/// must be a view index (`000.npy`, `7.png`, `000012.exr`), sorted by its
/// number, and the indices must be `0..n` without gaps, so that files are
/// never paired with the wrong camera by a text sort.
pub fn view_files(dir: &Path, extensions: &[&str], what: &str) -> Result<Vec<PathBuf>> {
    let mut indexed = Vec::new();
    for entry in std::fs::read_dir(dir)
        .with_context(|| format!("cannot list {what} in {}", dir.display()))?
    {
        let path = entry?.path();
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase())
            .unwrap_or_default();
        if !extensions.contains(&ext.as_str()) {
            continue;
        }
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let Ok(index) = stem.parse::<usize>() else {
            bail!(
                "{what} must be named by view index (000.npy, 001.npy, ...), found {}",
                path.display()
            );
        };
        indexed.push((index, path));
    }
    indexed.sort();
    for (k, (index, path)) in indexed.iter().enumerate() {
        if *index != k {
            bail!(
                "{what} are not numbered 0..{} without gaps (view {k} expected, found {}): {}",
                indexed.len(),
                index,
                path.display()
            );
        }
    }
    Ok(indexed.into_iter().map(|(_, p)| p).collect())
}

/// An error if `output` lies inside one of `protected` (folders whose files
/// a command reads), so that an output never replaces an input.
pub fn refuse_inside(output: &Path, protected: &[PathBuf]) -> Result<()> {
    let parent = output
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    // The nearest existing ancestor, canonicalised, with the folders still
    // to be created appended (a new output folder inside the data is refused
    // on the first run too).
    let mut existing = parent.to_path_buf();
    let mut missing = Vec::new();
    while !existing.exists() {
        match (
            existing.file_name().map(|n| n.to_owned()),
            existing.parent(),
        ) {
            (Some(name), Some(up)) => {
                missing.push(name);
                existing = if up.as_os_str().is_empty() {
                    PathBuf::from(".")
                } else {
                    up.to_path_buf()
                };
            }
            _ => return Ok(()),
        }
    }
    let Ok(mut parent) = existing.canonicalize() else {
        return Ok(());
    };
    for name in missing.iter().rev() {
        parent.push(name);
    }
    for dir in protected {
        if let Ok(d) = dir.canonicalize() {
            if parent.starts_with(&d) {
                bail!(
                    "refusing to write into the data this command reads ({}); choose another output: {}",
                    d.display(),
                    output.display()
                );
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn view_files_are_ordered_by_index_and_complete() {
        let dir = std::env::temp_dir().join(format!("recon-files-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        for name in ["0.npy", "10.npy", "2.npy", "1.npy", "notes.txt"] {
            std::fs::write(dir.join(name), b"x").unwrap();
        }
        let e = view_files(&dir, &["npy"], "depth maps")
            .unwrap_err()
            .to_string();
        assert!(e.contains("view 3 expected, found 10"), "{e}");
        std::fs::rename(dir.join("10.npy"), dir.join("3.npy")).unwrap();
        let f = view_files(&dir, &["npy"], "depth maps").unwrap();
        let names: Vec<_> = f
            .iter()
            .map(|p| p.file_name().unwrap().to_owned())
            .collect();
        assert_eq!(names, ["0.npy", "1.npy", "2.npy", "3.npy"]);
        std::fs::write(dir.join("a.npy"), b"x").unwrap();
        assert!(view_files(&dir, &["npy"], "depth maps").is_err());
        assert!(refuse_inside(&dir.join("m.ply"), std::slice::from_ref(&dir)).is_err());
        assert!(refuse_inside(&dir.join("new/deeper/m.ply"), std::slice::from_ref(&dir)).is_err());
        assert!(refuse_inside(
            &std::env::temp_dir().join("m.ply"),
            std::slice::from_ref(&dir)
        )
        .is_ok());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
