//! Helpers shared by the integration tests of the `bini` binary: where the
//! data lives, scratch folders that clean up after themselves, running the
//! binary, and small readers for the reference files.
//!
//! Every test file uses a different subset of these helpers.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::atomic::{AtomicU64, Ordering};

/// The shared folder beside the repository (`/work/shared` here, `../shared` in CI).
pub fn shared_dir() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared"))
}

/// A file or folder under the shared folder; panics (failing the test) when it
/// is missing, so that absent data can never make a test pass quietly.
pub fn shared(rel: &str) -> PathBuf {
    let p = shared_dir().join(rel);
    assert!(
        p.exists(),
        "shared data missing: {} (expected the shared folder beside the repository)",
        p.display()
    );
    p
}

/// A file of the sample shipped in the repository (`data/sample`); panics when missing.
pub fn sample(name: &str) -> PathBuf {
    let p = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../data/sample")).join(name);
    assert!(p.exists(), "sample file missing: {}", p.display());
    p
}

static COUNTER: AtomicU64 = AtomicU64::new(0);

/// A fresh, empty scratch folder under the system temp dir, removed on drop
/// (also when the test panics).
pub struct Scratch {
    path: PathBuf,
}

impl Scratch {
    /// Creates `relief-bini-cli-<tag>-<pid>-<n>` under `std::env::temp_dir()`.
    pub fn new(tag: &str) -> Self {
        let path = std::env::temp_dir().join(format!(
            "relief-bini-cli-{tag}-{}-{}",
            std::process::id(),
            COUNTER.fetch_add(1, Ordering::Relaxed)
        ));
        let _ = std::fs::remove_dir_all(&path);
        std::fs::create_dir_all(&path).expect("create scratch folder");
        Self { path }
    }

    /// The folder.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// A path inside the folder.
    pub fn join(&self, rel: &str) -> PathBuf {
        self.path.join(rel)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.path);
    }
}

/// Runs the `bini` binary built by cargo for this test run.
pub fn bini<I, S>(args: I) -> Output
where
    I: IntoIterator<Item = S>,
    S: AsRef<std::ffi::OsStr>,
{
    Command::new(env!("CARGO_BIN_EXE_bini"))
        .args(args)
        .output()
        .expect("spawn the bini binary")
}

/// The process's stdout and stderr, for failure messages.
pub fn describe(out: &Output) -> String {
    format!(
        "status {:?}\n--- stdout\n{}\n--- stderr\n{}",
        out.status.code(),
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// Runs `bini` and panics (with its output) unless it exits successfully.
pub fn bini_ok<I, S>(args: I) -> Output
where
    I: IntoIterator<Item = S>,
    S: AsRef<std::ffi::OsStr>,
{
    let out = bini(args);
    assert!(out.status.success(), "bini failed: {}", describe(&out));
    out
}

/// Parses the JSON report printed on stdout by `--json`.
pub fn stdout_json(out: &Output) -> serde_json::Value {
    serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("stdout is not JSON ({e}): {}", describe(out)))
}

/// A 1-D float64 `.npy` array (the reference's `energy.npy`).
pub fn read_npy_f64_1d(path: &Path) -> Vec<f64> {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("read {}: {e}", path.display()));
    let npy =
        npyz::NpyFile::new(&bytes[..]).unwrap_or_else(|e| panic!("parse {}: {e}", path.display()));
    assert_eq!(npy.shape().len(), 1, "{} is not 1-D", path.display());
    npy.into_vec::<f64>()
        .unwrap_or_else(|e| panic!("read float64 values of {}: {e}", path.display()))
}

/// A depth map file read with relief-io; panics with the path on error.
pub fn read_depth(path: &Path) -> relief_geom::DepthMap {
    relief_io::read_depth(path).unwrap_or_else(|e| panic!("{e}"))
}

/// The median of `v` (sorted in place); NaN for an empty slice.
pub fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Minimum and maximum of the finite values.
pub fn finite_range(v: &[f64]) -> (f64, f64) {
    v.iter()
        .filter(|x| x.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| {
            (lo.min(x), hi.max(x))
        })
}
