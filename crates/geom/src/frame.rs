//! Frames that normal-map files store their vectors in, and the conversion
//! to relief's camera frame (OpenCV: x right, y down, z forward).

/// The frame of the vectors stored in a normal-map file.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum NormalFrame {
    /// x right, y up, z toward the viewer: DiLiGenT, BiNI's data, StableNormal,
    /// Marigold. The default.
    #[default]
    OpenGl,
    /// x right, y down, z forward (normals facing the camera have z < 0).
    OpenCv,
}

impl NormalFrame {
    /// Converts a vector stored in this frame to the camera frame.
    #[inline]
    pub fn to_camera(self, n: [f64; 3]) -> [f64; 3] {
        match self {
            NormalFrame::OpenGl => [n[0], -n[1], -n[2]],
            NormalFrame::OpenCv => n,
        }
    }

    /// Converts a camera-frame vector to this frame.
    #[inline]
    pub fn from_camera(self, n: [f64; 3]) -> [f64; 3] {
        // Both conversions are their own inverse.
        self.to_camera(n)
    }

    /// Parses `opengl` or `opencv` (case-insensitive).
    pub fn parse(name: &str) -> Option<Self> {
        match name.to_ascii_lowercase().as_str() {
            "opengl" | "gl" => Some(NormalFrame::OpenGl),
            "opencv" | "cv" => Some(NormalFrame::OpenCv),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_facing() {
        // A normal facing the viewer in OpenGL points to -z in the camera frame.
        let n = NormalFrame::OpenGl.to_camera([0.0, 0.0, 1.0]);
        assert_eq!(n, [0.0, 0.0, -1.0]);
        for f in [NormalFrame::OpenGl, NormalFrame::OpenCv] {
            let v = [0.3, -0.4, 0.5];
            assert_eq!(f.from_camera(f.to_camera(v)), v);
        }
        assert_eq!(NormalFrame::parse("OpenCV"), Some(NormalFrame::OpenCv));
        assert_eq!(NormalFrame::parse("dx"), None);
    }
}
