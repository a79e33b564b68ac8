//! Writes a small degree-3 splat cloud with `write_splat_ply`, reads it back
//! and checks that it round-trips; `scripts/check_splat_ply.py` checks the
//! same file with `plyfile`.
//!
//! ```text
//! cargo run -p relief-io --release --example splat_ply -- OUT.ply
//! python3 scripts/check_splat_ply.py OUT.ply
//! ```
//!
//! Point `i` of the `N = 100` points holds (all exact in float32, the same
//! formulas as the script's): position `(i / 2, -i / 4, 1 + i / 8)`, normal
//! `(0, 0, 1)`, `f_dc = (i / 8, -i / 16, 0.25)`, `f_rest_k = (i + k) / 64`
//! for `k` in `0..45`, opacity `i / 16 - 2`, scales `(-i / 32, -1 - i / 32)`,
//! rotation `(1, 0, 0, i / 128)` as `(w, x, y, z)`.

use std::path::PathBuf;

use relief_io::{read_splat_ply, write_splat_ply, SplatCloud};

const N: usize = 100;
const REST: usize = 45;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args_os()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            std::env::temp_dir().join(format!("relief-splat-example-{}.ply", std::process::id()))
        });
    let f = |i: usize| i as f32;
    let cloud = SplatCloud {
        positions: (0..N)
            .map(|i| [f(i) / 2.0, -f(i) / 4.0, 1.0 + f(i) / 8.0])
            .collect(),
        normals: vec![[0.0, 0.0, 1.0]; N],
        f_dc: (0..N).map(|i| [f(i) / 8.0, -f(i) / 16.0, 0.25]).collect(),
        f_rest: (0..N * REST)
            .map(|j| (f(j / REST) + f(j % REST)) / 64.0)
            .collect(),
        opacity_logit: (0..N).map(|i| f(i) / 16.0 - 2.0).collect(),
        log_scales: (0..N).map(|i| [-f(i) / 32.0, -1.0 - f(i) / 32.0]).collect(),
        rotations_wxyz: (0..N).map(|i| [1.0, 0.0, 0.0, f(i) / 128.0]).collect(),
    };
    write_splat_ply(&path, &cloud)?;
    let back = read_splat_ply(&path)?;
    assert_eq!(back, cloud, "the splat cloud does not round-trip");
    assert_eq!(
        (back.len(), back.rest_per_point(), back.sh_degree()),
        (N, REST, Some(3))
    );
    println!(
        "{}: {} splats, {} f_rest floats each (SH degree 3), round trip exact",
        path.display(),
        back.len(),
        back.rest_per_point()
    );
    Ok(())
}
