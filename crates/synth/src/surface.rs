//! The analytic surfaces, their parameters, and their closed-form depth and
//! normal at any (sub-)pixel position.

use crate::normal::normal_from_depth_derivatives;
use crate::scene::Scene;
use relief_geom::{dot3, Projection};

/// Pixels whose normal makes a facing cosine `n · toward_camera` below this
/// with the view direction are outside the rendered mask (grazing views,
/// where normals are ill-conditioned; relief's choice, 0.1 ≈ 84°).
pub const MIN_FACING_COSINE: f64 = 0.1;

/// A plane `z = a + b·x + c·y` in camera coordinates.
///
/// `a` is not given directly: the plane passes through the point seen at the
/// image centre at depth `reference_depth + depth_offset * unit` (see
/// [`Scene`]), so the same parameters suit any image size and projection.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlaneParams {
    /// Depth at the image centre relative to the reference depth, in scene
    /// units. Default 0.
    pub depth_offset: f64,
    /// `b = ∂z/∂x` in the camera frame. Default 0.3.
    pub slope_x: f64,
    /// `c = ∂z/∂y` in the camera frame. Default -0.2.
    pub slope_y: f64,
}

impl Default for PlaneParams {
    fn default() -> Self {
        Self {
            depth_offset: 0.0,
            slope_x: 0.3,
            slope_y: -0.2,
        }
    }
}

/// A sphere in front of the camera; only its visible cap is rendered.
///
/// The centre lies on the ray through normalised image position `centre` at
/// the reference depth (see [`Scene`]); the radius is in scene units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SphereParams {
    /// Normalised image coordinates `(xi, eta)` of the centre's projection.
    /// Default `[0, 0]` (image centre).
    pub centre: [f64; 2],
    /// Radius in scene units ([`Scene::unit`]). Default 0.8 (the silhouette
    /// covers about 80% of the smaller image side).
    pub radius: f64,
    /// Pixels facing the camera with a cosine below this are masked out.
    /// Default [`MIN_FACING_COSINE`].
    pub min_facing_cosine: f64,
}

impl Default for SphereParams {
    fn default() -> Self {
        Self {
            centre: [0.0, 0.0],
            radius: 0.8,
            min_facing_cosine: MIN_FACING_COSINE,
        }
    }
}

/// One Gaussian bump `amplitude * exp(-|q - centre|² / (2 sigma²))` over
/// normalised image coordinates `q = (xi, eta)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bump {
    /// Centre in normalised image coordinates.
    pub centre: [f64; 2],
    /// Height in scene units; positive bumps come toward the camera (depth
    /// decreases), negative ones are dents.
    pub amplitude: f64,
    /// Standard deviation in normalised image coordinates (> 0).
    pub sigma: f64,
}

impl Bump {
    /// Value and gradient `(g, ∂g/∂xi, ∂g/∂eta)` at `(xi, eta)`.
    fn eval(&self, xi: f64, eta: f64) -> (f64, f64, f64) {
        let (dx, dy) = (xi - self.centre[0], eta - self.centre[1]);
        let s2 = self.sigma * self.sigma;
        let g = self.amplitude * (-(dx * dx + dy * dy) / (2.0 * s2)).exp();
        (g, -g * dx / s2, -g * dy / s2)
    }
}

/// A smooth sum of Gaussian bumps over the reference depth:
/// `d = reference_depth - unit * Σ bump(xi, eta)` as a function of pixel
/// coordinates.
#[derive(Clone, Debug, PartialEq)]
pub struct BumpsParams {
    /// The bumps. Default: two bumps and a dent with slopes up to about 1.
    pub bumps: Vec<Bump>,
}

impl Default for BumpsParams {
    fn default() -> Self {
        Self {
            bumps: vec![
                Bump {
                    centre: [-0.35, -0.3],
                    amplitude: 0.5,
                    sigma: 0.3,
                },
                Bump {
                    centre: [0.4, 0.15],
                    amplitude: 0.3,
                    sigma: 0.22,
                },
                Bump {
                    centre: [-0.1, 0.5],
                    amplitude: -0.25,
                    sigma: 0.3,
                },
            ],
        }
    }
}

/// A gently tilted surface with a bump, with a depth jump across a vertical
/// line: `d = reference_depth + unit * (tilt·(xi, eta) - bump(xi, eta) + h)`
/// where `h = height + tilt_change·(xi, eta)` right of the line (piece 1) and 0
/// left of it (piece 0). Because the jump height changes along the line, no
/// continuous surface has these normals: an integrator that does not model
/// discontinuities must smear the pieces near the jump. The change of slope
/// across the line (a kink) makes the jump visible all along it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepParams {
    /// Position of the jump as a fraction of the width: pixels with
    /// `col < round(split * width)` are piece 0, the others piece 1.
    /// Default 0.5.
    pub split: f64,
    /// Depth jump in scene units, piece 1 minus piece 0 (positive: the right
    /// piece is farther). Default 0.4.
    pub height: f64,
    /// Tilt `(∂f/∂xi, ∂f/∂eta)` of the smooth part. Default `[0.25, 0.1]`.
    pub tilt: [f64; 2],
    /// Extra tilt of piece 1 `(∂h/∂xi, ∂h/∂eta)`: the jump grows by
    /// `tilt_change[1]` per unit of `eta` along the line. Default `[-0.5, 0.3]`.
    pub tilt_change: [f64; 2],
    /// A bump centred in the image, toward the camera. Default amplitude 0.25,
    /// sigma 0.4.
    pub bump: Bump,
}

impl Default for StepParams {
    fn default() -> Self {
        Self {
            split: 0.5,
            height: 0.4,
            tilt: [0.25, 0.1],
            tilt_change: [-0.5, 0.3],
            bump: Bump {
                centre: [0.0, 0.0],
                amplitude: 0.25,
                sigma: 0.4,
            },
        }
    }
}

impl StepParams {
    /// The first column of piece 1 in an image `width` pixels wide.
    pub fn column(&self, width: usize) -> usize {
        let c = (self.split * width as f64).round();
        if c.is_nan() || c <= 0.0 {
            0
        } else {
            (c as usize).min(width)
        }
    }
}

/// An analytic surface with closed-form depth and normals; see each params
/// struct for its definition.
#[derive(Clone, Debug, PartialEq)]
pub enum Surface {
    /// A plane in camera coordinates.
    TiltedPlane(PlaneParams),
    /// The visible cap of a sphere.
    SphereCap(SphereParams),
    /// Gaussian bumps over a base depth.
    Bumps(BumpsParams),
    /// A smooth surface with a depth jump across a vertical line; two pieces.
    Step(StepParams),
}

impl Surface {
    /// The default tilted plane.
    pub fn plane_default() -> Self {
        Surface::TiltedPlane(PlaneParams::default())
    }

    /// The default sphere cap.
    pub fn sphere_default() -> Self {
        Surface::SphereCap(SphereParams::default())
    }

    /// The default bumps.
    pub fn bumps_default() -> Self {
        Surface::Bumps(BumpsParams::default())
    }

    /// The default step.
    pub fn step_default() -> Self {
        Surface::Step(StepParams::default())
    }

    /// All four default surfaces: plane, sphere, bumps, step.
    pub fn defaults() -> Vec<Surface> {
        vec![
            Self::plane_default(),
            Self::sphere_default(),
            Self::bumps_default(),
            Self::step_default(),
        ]
    }

    /// `"plane"`, `"sphere"`, `"bumps"` or `"step"`.
    pub fn name(&self) -> &'static str {
        match self {
            Surface::TiltedPlane(_) => "plane",
            Surface::SphereCap(_) => "sphere",
            Surface::Bumps(_) => "bumps",
            Surface::Step(_) => "step",
        }
    }

    /// Places the surface in front of `projection` for a `width x height`
    /// image, ready to be sampled.
    pub fn prepare(&self, width: usize, height: usize, projection: &Projection) -> PreparedSurface {
        let scene = Scene::new(width, height, projection);
        let kind = match self {
            Surface::TiltedPlane(p) => {
                let z0 = scene.reference_depth + p.depth_offset * scene.unit;
                let c = scene
                    .projection
                    .unproject(scene.centre_col, scene.centre_row, z0);
                Kind::Plane {
                    a: c[2] - p.slope_x * c[0] - p.slope_y * c[1],
                    b: p.slope_x,
                    c: p.slope_y,
                }
            }
            Surface::SphereCap(p) => Kind::Sphere {
                centre: scene.reference_point(p.centre[0], p.centre[1]),
                radius: p.radius * scene.unit,
                min_facing: p.min_facing_cosine,
            },
            Surface::Bumps(p) => Kind::Bumps(p.bumps.clone()),
            Surface::Step(p) => Kind::Step {
                params: *p,
                column: p.column(width),
            },
        };
        PreparedSurface { scene, kind }
    }
}

/// The closed-form depth and normal at one pixel position.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    /// Depth along the optical axis.
    pub depth: f64,
    /// Unit normal in the camera frame, facing the camera.
    pub normal: [f64; 3],
    /// `normal · toward_camera`, in `(0, 1]`.
    pub facing: f64,
    /// Smooth piece: 0, or 1 right of a step's jump.
    pub piece: u32,
}

#[derive(Clone, Debug, PartialEq)]
enum Kind {
    Plane {
        a: f64,
        b: f64,
        c: f64,
    },
    Sphere {
        centre: [f64; 3],
        radius: f64,
        min_facing: f64,
    },
    Bumps(Vec<Bump>),
    Step {
        params: StepParams,
        column: usize,
    },
}

/// A surface placed for one image size and projection (see [`Surface::prepare`]).
#[derive(Clone, Debug, PartialEq)]
pub struct PreparedSurface {
    scene: Scene,
    kind: Kind,
}

impl PreparedSurface {
    /// The placement used.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The sphere's camera-frame centre and radius, for a sphere cap.
    pub fn sphere(&self) -> Option<([f64; 3], f64)> {
        match self.kind {
            Kind::Sphere { centre, radius, .. } => Some((centre, radius)),
            _ => None,
        }
    }

    /// Depth and normal at pixel position `(col, row)` (integer at pixel
    /// centres; any real position is allowed), or `None` where the surface is
    /// not defined: off the sphere, behind a perspective camera, or facing the
    /// camera with a cosine below the minimum ([`MIN_FACING_COSINE`] or the
    /// sphere's own).
    pub fn sample(&self, col: f64, row: f64) -> Option<Sample> {
        let proj = &self.scene.projection;
        let (depth, normal, piece, min_facing) = match &self.kind {
            Kind::Plane { a, b, c } => {
                let (d, d_col, d_row) = match proj {
                    Projection::Orthographic { pixel_size: s } => {
                        (a + b * col * s + c * row * s, b * s, c * s)
                    }
                    Projection::Perspective(k) => {
                        let r = k.ray(col, row);
                        let den = 1.0 - b * r[0] - c * r[1];
                        let d = a / den;
                        let q = a / (den * den);
                        (d, q * b / k.fx, q * c / k.fy)
                    }
                };
                let n = normal_from_depth_derivatives(proj, col, row, d, d_col, d_row);
                (d, n, 0, MIN_FACING_COSINE)
            }
            Kind::Sphere {
                centre,
                radius,
                min_facing,
            } => {
                let (depth, p) = sphere_hit(proj, col, row, *centre, *radius)?;
                let n = [
                    (p[0] - centre[0]) / radius,
                    (p[1] - centre[1]) / radius,
                    (p[2] - centre[2]) / radius,
                ];
                (depth, n, 0, *min_facing)
            }
            Kind::Bumps(bumps) => {
                let (xi, eta) = self.scene.normalised(col, row);
                let (mut f, mut f_xi, mut f_eta) = (0.0, 0.0, 0.0);
                for b in bumps {
                    let (g, gx, gy) = b.eval(xi, eta);
                    f -= g;
                    f_xi -= gx;
                    f_eta -= gy;
                }
                let (d, n) = self.depth_function(col, row, f, f_xi, f_eta);
                (d, n, 0, MIN_FACING_COSINE)
            }
            Kind::Step { params, column } => {
                let (xi, eta) = self.scene.normalised(col, row);
                let (g, gx, gy) = params.bump.eval(xi, eta);
                let piece = u32::from(col >= *column as f64 - 0.5);
                let [c_xi, c_eta] = params.tilt_change;
                let (jump, jump_xi, jump_eta) = if piece == 1 {
                    let (line_xi, _) = self.scene.normalised(*column as f64 - 0.5, row);
                    (
                        params.height + c_xi * (xi - line_xi) + c_eta * eta,
                        c_xi,
                        c_eta,
                    )
                } else {
                    (0.0, 0.0, 0.0)
                };
                let f = params.tilt[0] * xi + params.tilt[1] * eta - g + jump;
                let (d, n) = self.depth_function(
                    col,
                    row,
                    f,
                    params.tilt[0] + jump_xi - gx,
                    params.tilt[1] + jump_eta - gy,
                );
                (d, n, piece, MIN_FACING_COSINE)
            }
        };
        let valid_depth = match proj {
            Projection::Orthographic { .. } => depth.is_finite(),
            Projection::Perspective(_) => depth.is_finite() && depth > 0.0,
        };
        if !valid_depth || !normal.iter().all(|v| v.is_finite()) {
            return None;
        }
        let facing = dot3(normal, proj.toward_camera(col, row));
        (facing >= min_facing && facing > 0.0).then_some(Sample {
            depth,
            normal,
            facing,
            piece,
        })
    }

    /// Depth `reference_depth + unit * f` and its normal, from `f` and its
    /// gradient over normalised image coordinates.
    fn depth_function(&self, col: f64, row: f64, f: f64, f_xi: f64, f_eta: f64) -> (f64, [f64; 3]) {
        let s = &self.scene;
        let d = s.reference_depth + s.unit * f;
        let k = s.unit / s.half_size;
        let n = normal_from_depth_derivatives(&s.projection, col, row, d, k * f_xi, k * f_eta);
        (d, n)
    }
}

/// Depth and camera-frame point where the line of sight of `(col, row)`
/// first meets the sphere, if it does in front of the camera.
fn sphere_hit(
    proj: &Projection,
    col: f64,
    row: f64,
    centre: [f64; 3],
    radius: f64,
) -> Option<(f64, [f64; 3])> {
    match proj {
        Projection::Orthographic { .. } => {
            let p = proj.unproject(col, row, 0.0);
            let (dx, dy) = (p[0] - centre[0], p[1] - centre[1]);
            let q = radius * radius - dx * dx - dy * dy;
            (q > 0.0).then(|| {
                let z = centre[2] - q.sqrt();
                (z, [p[0], p[1], z])
            })
        }
        Projection::Perspective(k) => {
            // |t r - C|² = R² with r = K^-1 (col, row, 1), so depth = t.
            let r = k.ray(col, row);
            let a = dot3(r, r);
            let b = dot3(r, centre);
            let c = dot3(centre, centre) - radius * radius;
            let disc = b * b - a * c;
            // c <= 0: the camera is inside the sphere; b <= 0: behind it.
            if disc <= 0.0 || c <= 0.0 || b <= 0.0 {
                return None;
            }
            // The nearer root (b - sqrt(disc)) / a, in its cancellation-free form.
            let t = c / (b + disc.sqrt());
            Some((t, [t * r[0], t * r[1], t]))
        }
    }
}
