//! Atomic file writes: write a temporary file beside the target, then rename.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::IoError;

static COUNTER: AtomicU64 = AtomicU64::new(0);

/// The temporary file `.NAME.tmp-PID-N` in the target's directory.
fn temp_path(path: &Path) -> Result<PathBuf, IoError> {
    let name = path
        .file_name()
        .ok_or_else(|| IoError::bad_input(path, "the output path does not name a file"))?;
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let temp_name = format!(
        ".{}.tmp-{}-{}",
        name.to_string_lossy(),
        std::process::id(),
        n
    );
    Ok(match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => dir.join(temp_name),
        _ => PathBuf::from(temp_name),
    })
}

/// Writes `path` atomically: `fill` writes the contents into a temporary file in
/// the same directory, which is then renamed over `path`. Readers never see a
/// half-written file; on any error the temporary file is removed and an
/// existing `path` is left untouched.
///
/// ```
/// # let dir = std::env::temp_dir().join(format!("relief-io-atomic-doc-{}", std::process::id()));
/// # std::fs::create_dir_all(&dir).unwrap();
/// use std::io::Write;
/// let path = dir.join("hello.txt");
/// relief_io::write_atomic(&path, |w| w.write_all(b"hello")).unwrap();
/// assert_eq!(std::fs::read_to_string(&path).unwrap(), "hello");
/// # std::fs::remove_dir_all(&dir).unwrap();
/// ```
pub fn write_atomic<F>(path: &Path, fill: F) -> Result<(), IoError>
where
    F: FnOnce(&mut BufWriter<File>) -> std::io::Result<()>,
{
    let temp = temp_path(path)?;
    let write_err = |error| IoError::Write {
        path: path.to_path_buf(),
        error,
    };
    let file = File::create(&temp).map_err(write_err)?;
    let mut writer = BufWriter::new(file);
    let result = fill(&mut writer)
        .and_then(|()| writer.flush())
        .and_then(|()| {
            drop(writer);
            std::fs::rename(&temp, path)
        });
    if let Err(error) = result {
        let _ = std::fs::remove_file(&temp);
        return Err(write_err(error));
    }
    Ok(())
}

/// Writes a text file (e.g. a JSON report) atomically.
pub fn write_text(path: &Path, text: &str) -> Result<(), IoError> {
    write_atomic(path, |w| w.write_all(text.as_bytes()))
}

/// Writes raw bytes to a file atomically.
pub fn write_bytes(path: &Path, bytes: &[u8]) -> Result<(), IoError> {
    write_atomic(path, |w| w.write_all(bytes))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::temp_dir;

    fn leftovers(dir: &Path) -> Vec<String> {
        std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.contains(".tmp-"))
            .collect()
    }

    #[test]
    fn replaces_existing_file_and_leaves_no_temp() {
        let dir = temp_dir("atomic");
        let path = dir.join("report.json");
        std::fs::write(&path, "old contents that are longer").unwrap();
        write_text(&path, "{\"ok\": true}").unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "{\"ok\": true}");
        assert!(leftovers(&dir).is_empty());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn failed_write_removes_temp_and_keeps_old_file() {
        let dir = temp_dir("atomic-fail");
        let path = dir.join("out.bin");
        std::fs::write(&path, "keep").unwrap();
        let err = write_atomic(&path, |w| {
            w.write_all(b"partial")?;
            Err(std::io::Error::other("encoder failed"))
        })
        .unwrap_err();
        let msg = err.to_string();
        assert!(
            msg.starts_with("cannot write file (encoder failed)"),
            "{msg}"
        );
        assert!(msg.ends_with(&path.display().to_string()), "{msg}");
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "keep");
        assert!(leftovers(&dir).is_empty());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn missing_directory_errors() {
        let dir = temp_dir("atomic-missing");
        let path = dir.join("no/such/dir/out.txt");
        let err = write_text(&path, "x").unwrap_err();
        assert!(err.to_string().ends_with(&path.display().to_string()));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
