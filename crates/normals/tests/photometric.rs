//! Photometric stereo on a rendered sphere with a DiLiGenT-like set of 96
//! lights: exact without shadows, robust to attached shadows and to a
//! specular lobe.

use relief_geom::{dot3, Grid, Mask, NormalMap};
use relief_normals::{photometric_stereo, LightSet, NormalsError, PsParams};

const S: usize = 64;

/// A sphere cap (facing cosine >= 0.3) seen orthographically: camera-frame
/// unit normals facing the camera.
fn sphere() -> (NormalMap, Mask) {
    let (c, r) = ((S as f64 - 1.0) / 2.0, 0.45 * S as f64);
    let n = Grid::from_fn(S, S, |col, row| {
        let (x, y) = ((col as f64 - c) / r, (row as f64 - c) / r);
        let q = 1.0 - x * x - y * y;
        if q >= 0.09 {
            [x, y, -q.sqrt()]
        } else {
            [f64::NAN; 3]
        }
    });
    let mask = n.map(|v| v[0].is_finite());
    (n, mask)
}

/// 96 lights on the camera side, within about 40 degrees of the view axis,
/// with coloured intensities.
fn lights() -> LightSet {
    let mut directions = Vec::new();
    let mut intensities = Vec::new();
    for i in 0..12 {
        for j in 0..8 {
            let (x, y) = (-0.8 + 1.6 * i as f64 / 11.0, -0.6 + 1.2 * j as f64 / 7.0);
            let l = [x, y, -1.0];
            let len = dot3(l, l).sqrt();
            directions.push([l[0] / len, l[1] / len, l[2] / len]);
            intensities.push([0.8 + 0.01 * i as f64, 1.0, 1.1 - 0.01 * j as f64]);
        }
    }
    LightSet {
        directions,
        intensities,
    }
}

/// Renders `albedo * shade(n, l) * e` (+ a specular lobe).
fn render(n: &NormalMap, lights: &LightSet, clamp: bool, specular: f64) -> Vec<Grid<[f64; 3]>> {
    let view = [0.0, 0.0, -1.0];
    lights
        .directions
        .iter()
        .zip(&lights.intensities)
        .map(|(l, e)| {
            n.map(|nv| {
                if !nv[0].is_finite() {
                    return [0.0; 3];
                }
                let mut d = dot3(*nv, *l);
                if clamp {
                    d = d.max(0.0);
                }
                let mut v = 0.7 * d;
                if specular > 0.0 && d > 0.0 {
                    let r = [
                        2.0 * d * nv[0] - l[0],
                        2.0 * d * nv[1] - l[1],
                        2.0 * d * nv[2] - l[2],
                    ];
                    v += specular * dot3(r, view).max(0.0).powi(40);
                }
                [v * e[0], v * e[1], v * e[2]]
            })
        })
        .collect()
}

fn mean_error_deg(est: &NormalMap, gt: &NormalMap, mask: &Mask) -> f64 {
    let (mut s, mut c) = (0.0, 0);
    for i in 0..gt.len() {
        if mask.as_slice()[i] {
            let d = dot3(est.as_slice()[i], gt.as_slice()[i]).clamp(-1.0, 1.0);
            s += d.acos().to_degrees();
            c += 1;
        }
    }
    s / c as f64
}

/// Mean angular errors (degrees) of least squares and of the robust variant.
fn plain_and_robust(
    n: &NormalMap,
    mask: &Mask,
    l: &LightSet,
    images: &[Grid<[f64; 3]>],
) -> (f64, f64) {
    let plain = photometric_stereo(images, l, mask, &PsParams::default()).unwrap();
    let robust = PsParams {
        robust: true,
        ..PsParams::default()
    };
    let robust = photometric_stereo(images, l, mask, &robust).unwrap();
    (
        mean_error_deg(&plain.normals, n, mask),
        mean_error_deg(&robust.normals, n, mask),
    )
}

#[test]
fn lambertian_without_shadows_is_exact() {
    let (n, mask) = sphere();
    let l = lights();
    let out =
        photometric_stereo(&render(&n, &l, false, 0.0), &l, &mask, &PsParams::default()).unwrap();
    let e = mean_error_deg(&out.normals, &n, &mask);
    println!("no shadows, least squares: {e:.2e} deg");
    assert!(e < 0.05, "{e} deg");
    let a = out.albedo.at(S / 2, S / 2);
    assert!((a - 0.7).abs() < 1e-9, "albedo {a}");
}

#[test]
fn robust_variant_handles_attached_shadows() {
    let (n, mask) = sphere();
    let l = lights();
    let (ep, er) = plain_and_robust(&n, &mask, &l, &render(&n, &l, true, 0.0));
    println!("attached shadows: least squares {ep:.3} deg, robust {er:.3} deg");
    assert!(er < 0.5, "robust {er} deg");
}

#[test]
fn robust_variant_beats_least_squares_on_highlights() {
    let (n, mask) = sphere();
    let l = lights();
    let (ep, er) = plain_and_robust(&n, &mask, &l, &render(&n, &l, true, 0.6));
    println!("specular: least squares {ep:.3} deg, robust {er:.3} deg");
    assert!(er * 2.0 < ep, "robust {er} vs least squares {ep}");
}

#[test]
fn bad_inputs_are_errors() {
    let (n, mask) = sphere();
    let l = lights();
    let images = render(&n, &l, false, 0.0);
    assert_eq!(
        photometric_stereo(&images[..2], &l, &mask, &PsParams::default()).unwrap_err(),
        NormalsError::TooFewImages(2)
    );
    let mut short = l.clone();
    short.directions.pop();
    assert!(matches!(
        photometric_stereo(&images, &short, &mask, &PsParams::default()),
        Err(NormalsError::LightCount {
            images: 96,
            lights: 95,
            ..
        })
    ));
    let small = Mask::filled(8, 8, true);
    assert!(matches!(
        photometric_stereo(&images, &l, &small, &PsParams::default()),
        Err(NormalsError::SizeMismatch { index: 0, .. })
    ));
}
