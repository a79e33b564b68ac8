//! relief's OBJ reader against tobj 4 on the same files, in one process:
//! median of 5 reads each, the counts both give, whether tobj keeps the
//! file's vertex order, and what each says about malformed lines.
//!
//! ```text
//! cargo run --release -p relief-io --example obj_readers [FILE.obj ...]
//! ```
//!
//! Without arguments it reads the shared Stanford bunny and Keenan Crane's
//! spot (triangulated and quadrangulated) from `../shared/data`. The numbers
//! it printed are recorded in ARCHITECTURE.md (Decisions).

use std::path::{Path, PathBuf};
use std::time::Instant;

fn median_ms(mut f: impl FnMut()) -> f64 {
    let mut times: Vec<f64> = (0..5)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    times.sort_by(f64::total_cmp);
    times[2]
}

fn tobj_options() -> tobj::LoadOptions {
    tobj::LoadOptions {
        triangulate: true,
        ignore_points: true,
        ignore_lines: true,
        single_index: false,
    }
}

/// Positions and triangles.
type Mesh = (Vec<[f64; 3]>, Vec<[u32; 3]>);

/// All of tobj's models as one mesh: positions (f32 in tobj) and triangles.
fn tobj_mesh(path: &Path) -> Result<Mesh, tobj::LoadError> {
    let (models, _) = tobj::load_obj(path, &tobj_options())?;
    let mut positions = Vec::new();
    let mut triangles = Vec::new();
    for m in models {
        let base = positions.len() as u32;
        positions.extend(
            m.mesh
                .positions
                .chunks_exact(3)
                .map(|p| [p[0] as f64, p[1] as f64, p[2] as f64]),
        );
        triangles.extend(
            m.mesh
                .indices
                .chunks_exact(3)
                .map(|t| [base + t[0], base + t[1], base + t[2]]),
        );
    }
    Ok((positions, triangles))
}

fn main() {
    let shared = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data");
    let mut files: Vec<PathBuf> = std::env::args_os().skip(1).map(PathBuf::from).collect();
    if files.is_empty() {
        files = [
            "stanford-bunny/stanford-bunny.obj",
            "keenan-spot/spot_triangulated.obj",
            "keenan-spot/spot_quadrangulated.obj",
        ]
        .iter()
        .map(|f| shared.join(f))
        .collect();
    }
    println!(
        "{} cores; median of 5 reads, same process",
        std::thread::available_parallelism().map_or(0, |n| n.get())
    );
    for file in &files {
        let ours = relief_io::read_obj(file).expect("relief reads it");
        let (tp, tt) = tobj_mesh(file).expect("tobj reads it");
        let ours_ms = median_ms(|| {
            relief_io::read_obj(file).unwrap();
        });
        let tobj_ms = median_ms(|| {
            tobj_mesh(file).unwrap();
        });
        let same_order = tp.len() == ours.positions.len()
            && tp
                .iter()
                .zip(&ours.positions)
                .all(|(a, b)| (0..3).all(|k| (a[k] - b[k]).abs() <= 1e-6 * b[k].abs().max(1.0)));
        println!(
            "{}: relief {} vertices, {} triangles, {ours_ms:.1} ms; tobj {} vertices, {} triangles, \
             {tobj_ms:.1} ms; tobj keeps the file's vertex order: {same_order}",
            file.file_name().unwrap().to_string_lossy(),
            ours.vertex_count(),
            ours.triangle_count(),
            tp.len(),
            tt.len(),
        );
    }
    // What each reader says about a malformed file, and about an unused vertex.
    let dir = std::env::temp_dir().join(format!("relief-obj-readers-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("case.obj");
    for text in [
        "v 0 0 0\nv 1 0\nv 0 1 0\nf 1 2 3\n",
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2\n",
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n",
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n",
        "v 9 9 9\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 2 3 4\n",
    ] {
        std::fs::write(&path, text).unwrap();
        let ours = match relief_io::read_obj(&path) {
            Ok(m) => format!("{} vertices", m.vertex_count()),
            Err(e) => e
                .to_string()
                .replace(&path.display().to_string(), "case.obj"),
        };
        let theirs = match tobj_mesh(&path) {
            Ok((p, t)) => format!("{} vertices, {} triangles", p.len(), t.len()),
            Err(e) => format!("error: {e}"),
        };
        println!("{text:?}\n  relief: {ours}\n  tobj:   {theirs}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
