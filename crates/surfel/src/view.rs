//! A training or rendering view: pinhole intrinsics and a rigid pose, in
//! the surfel crate's scalar type.

use crate::{Pinhole, Real};

/// A camera looking at the scene: `p_camera = camera_from_world · p_world`
/// (OpenCV frame), pixels of `width x height` with centres at integer
/// coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct View {
    /// Intrinsics, pixels.
    pub intrinsics: Pinhole,
    /// Rotation of `camera_from_world` (rows).
    pub rotation: [[Real; 3]; 3],
    /// Translation of `camera_from_world`.
    pub translation: [Real; 3],
    /// Image width, pixels.
    pub width: usize,
    /// Image height, pixels.
    pub height: usize,
}

impl View {
    /// The view of a relief camera (whose pose is `world_from_camera`).
    pub fn from_camera(camera: &relief_geom::Camera) -> Self {
        let cw = camera.camera_from_world();
        let k = camera.intrinsics;
        Self {
            intrinsics: Pinhole {
                fx: k.fx as Real,
                fy: k.fy as Real,
                cx: k.cx as Real,
                cy: k.cy as Real,
            },
            rotation: cw.rotation.map(|r| r.map(|v| v as Real)),
            translation: cw.translation.map(|v| v as Real),
            width: camera.width,
            height: camera.height,
        }
    }

    /// A world point in the camera frame.
    #[inline]
    pub fn to_camera(&self, p: [Real; 3]) -> [Real; 3] {
        let r = &self.rotation;
        let t = self.translation;
        [0, 1, 2].map(|i| r[i][0] * p[0] + r[i][1] * p[1] + r[i][2] * p[2] + t[i])
    }

    /// A world direction in the camera frame.
    #[inline]
    pub fn rotate(&self, v: [Real; 3]) -> [Real; 3] {
        let r = &self.rotation;
        [0, 1, 2].map(|i| r[i][0] * v[0] + r[i][1] * v[1] + r[i][2] * v[2])
    }

    /// A camera-frame direction in the world frame (`Rᵀ v`).
    #[inline]
    pub fn rotate_back(&self, v: [Real; 3]) -> [Real; 3] {
        let r = &self.rotation;
        [0, 1, 2].map(|j| r[0][j] * v[0] + r[1][j] * v[1] + r[2][j] * v[2])
    }

    /// The camera centre in the world frame, `-Rᵀ t`.
    pub fn centre(&self) -> [Real; 3] {
        self.rotate_back(self.translation).map(|v| -v)
    }

    /// The number of pixels.
    pub fn pixels(&self) -> usize {
        self.width * self.height
    }
}
