//! relief's PLY reader against ply-rs-bw 4 on 2-million-point binary PLY
//! clouds (the size of DTU's `Points/stl/stlNNN_total.ply` files), in one
//! process: median of 5 reads each, alternating, and a check that both give
//! the same points.
//!
//! ```text
//! cargo run --release -p relief-io --example ply_readers [POINTS]
//! ```
//!
//! The clouds are written by relief's `write_ply` into the temp directory:
//! float `x y z` (as `write_dtu_eval` writes DTU's points), and float
//! `x y z nx ny nz`. ply-rs-bw parses straight into a typed struct through
//! its `PropertyAccess` setters (its fast path, not the `DefaultElement`
//! maps). The numbers it printed are recorded in ARCHITECTURE.md (Decisions).

use std::io::BufReader;
use std::path::Path;
use std::time::Instant;

use ply_rs_bw::parser::{Parser, Reader};
use ply_rs_bw::ply::{PropertyAccess, PropertyAccessResult};
use relief_geom::TriMesh;

/// A vertex as ply-rs-bw fills it: position and normal (NaN if absent).
struct Vertex([f32; 3], [f32; 3]);

impl PropertyAccess for Vertex {
    fn new() -> Self {
        Vertex([0.0; 3], [f32::NAN; 3])
    }
    fn set_float(&mut self, name: &str, value: f32) -> PropertyAccessResult {
        match name {
            "x" => self.0[0] = value,
            "y" => self.0[1] = value,
            "z" => self.0[2] = value,
            "nx" => self.1[0] = value,
            "ny" => self.1[1] = value,
            "nz" => self.1[2] = value,
            _ => return PropertyAccessResult::Ignored,
        }
        PropertyAccessResult::Set
    }
}

/// A face, whose list ply-rs-bw reads and this benchmark drops.
struct Face;

impl PropertyAccess for Face {
    fn new() -> Self {
        Face
    }
}

/// The points (and normals, where the file has them) of a PLY file through
/// ply-rs-bw, as relief's `TriMesh`.
fn ply_rs_points(path: &Path) -> TriMesh {
    let mut reader = Reader::new(BufReader::new(std::fs::File::open(path).unwrap()));
    let vertex_parser = Parser::<Vertex>::new();
    let face_parser = Parser::<Face>::new();
    let header = vertex_parser.read_header(&mut reader).unwrap();
    let mut mesh = TriMesh::default();
    for element in header.elements.values() {
        match element.name.as_str() {
            "vertex" => {
                let vertices = vertex_parser
                    .read_payload_for_element(&mut reader, element, &header)
                    .unwrap();
                mesh.positions = vertices.iter().map(|v| v.0.map(f64::from)).collect();
                if vertices.iter().all(|v| !v.1[0].is_nan()) {
                    mesh.normals = vertices.iter().map(|v| v.1.map(f64::from)).collect();
                }
            }
            _ => {
                face_parser
                    .read_payload_for_element(&mut reader, element, &header)
                    .unwrap();
            }
        }
    }
    mesh
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .map_or(2_000_000, |a| a.parse().expect("POINTS is a count"));
    let dir = std::env::temp_dir().join(format!("relief-ply-readers-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // A deterministic cloud in a DTU-like box (millimetres).
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let positions: Vec<[f64; 3]> = (0..n)
        .map(|_| {
            [
                next() * 400.0 - 200.0,
                next() * 300.0 - 150.0,
                next() * 200.0 + 500.0,
            ]
        })
        .collect();
    let normals: Vec<[f64; 3]> = positions
        .iter()
        .map(|p| {
            let l = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
            p.map(|c| c / l)
        })
        .collect();
    println!(
        "{} cores; {n} points; median of 5 reads, alternating, same process",
        std::thread::available_parallelism().map_or(0, |c| c.get())
    );
    for (label, cloud) in [
        (
            "x y z",
            TriMesh {
                positions: positions.clone(),
                ..Default::default()
            },
        ),
        (
            "x y z nx ny nz",
            TriMesh {
                positions: positions.clone(),
                normals,
                ..Default::default()
            },
        ),
    ] {
        let path = dir.join("cloud.ply");
        relief_io::write_ply(&path, &cloud).unwrap();
        let bytes = std::fs::metadata(&path).unwrap().len();
        let ours = relief_io::read_ply(&path).unwrap();
        let theirs = ply_rs_points(&path);
        assert_eq!(ours.positions.len(), n);
        assert_eq!(ours.positions, theirs.positions, "the readers disagree");
        assert_eq!(ours.normals.len(), theirs.normals.len());
        let worst = ours
            .normals
            .iter()
            .zip(&theirs.normals)
            .flat_map(|(a, b)| (0..3).map(move |k| (a[k] - b[k]).abs()))
            .fold(0.0, f64::max);
        assert!(worst < 1e-6, "normals differ by {worst}");
        let (mut t_ours, mut t_theirs) = (Vec::new(), Vec::new());
        for _ in 0..5 {
            let t = Instant::now();
            std::hint::black_box(relief_io::read_ply(&path).unwrap());
            t_ours.push(t.elapsed().as_secs_f64() * 1e3);
            let t = Instant::now();
            std::hint::black_box(ply_rs_points(&path));
            t_theirs.push(t.elapsed().as_secs_f64() * 1e3);
        }
        let (a, b) = (median(t_ours), median(t_theirs));
        println!(
            "{label} ({:.1} MB): relief read_ply {a:.0} ms, ply-rs-bw {b:.0} ms ({:.2}x)",
            bytes as f64 / 1e6,
            b / a
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
