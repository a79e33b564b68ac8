//! Preprocessing (image to the network's input tensor) and postprocessing
//! (the decoder's output back to a normal map at the image's size), after
//! StableNormal's `hubconf.resize_image` and diffusers'
//! `MarigoldImageProcessor` (`../shared/reference/stablenormal.md` §1.3).

use candle_core::{Device, Tensor};
use relief_geom::{Grid, NormalMap};

use crate::StableNormalError;

/// Sizes of the preprocessing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PreprocessParams {
    /// The longer side is first scaled to this and both sides rounded to
    /// multiples of 64 (StableNormal's `resolution`, 1024).
    pub resolution: usize,
    /// Then the longer side is scaled to this (the pipeline's
    /// `processing_resolution`, 768).
    pub processing_resolution: usize,
    /// Sides are padded (replicating the last row and column) to multiples
    /// of this (the VAE's factor, 8).
    pub pad_multiple: usize,
}

impl Default for PreprocessParams {
    fn default() -> Self {
        Self {
            resolution: 1024,
            processing_resolution: 768,
            pad_multiple: 8,
        }
    }
}

/// The sizes one image goes through.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Sizes {
    /// The input image, width x height.
    pub input: (usize, usize),
    /// After the first resize (multiples of 64).
    pub rounded: (usize, usize),
    /// At the processing resolution, before padding.
    pub processing: (usize, usize),
    /// After padding: the network's input.
    pub padded: (usize, usize),
}

impl PreprocessParams {
    /// The sizes for an input of `width` x `height`.
    pub fn sizes(&self, width: usize, height: usize) -> Result<Sizes, StableNormalError> {
        if width == 0 || height == 0 {
            return Err(StableNormalError::Input("the image is empty".into()));
        }
        if self.resolution < 64 || self.processing_resolution == 0 || self.pad_multiple == 0 {
            return Err(StableNormalError::Input(format!(
                "resolution {} (at least 64) and processing resolution {} must be positive",
                self.resolution, self.processing_resolution
            )));
        }
        let long = width.max(height) as f64;
        let k = self.resolution as f64 / long;
        let r64 = |s: usize| (((s as f64 * k) / 64.0).round() as usize).max(1) * 64;
        let rounded = (r64(width), r64(height));
        let long1 = rounded.0.max(rounded.1) as f64;
        let k2 = self.processing_resolution as f64 / long1;
        let sc = |s: usize| ((s as f64 * k2).round() as usize).max(1);
        let processing = (sc(rounded.0), sc(rounded.1));
        let m = self.pad_multiple;
        let padded = (processing.0.div_ceil(m) * m, processing.1.div_ceil(m) * m);
        Ok(Sizes {
            input: (width, height),
            rounded,
            processing,
            padded,
        })
    }
}

/// Resamples `src` (channels interleaved, `w` x `h`) to `nw` x `nh` with
/// the triangle filter, widened by the scale when shrinking: PyTorch's
/// `interpolate(mode="bilinear", align_corners=False, antialias=aa)`;
/// without `aa` a shrink samples plain bilinear.
pub fn resize_bilinear(
    src: &[f32],
    w: usize,
    h: usize,
    channels: usize,
    nw: usize,
    nh: usize,
    antialias: bool,
) -> Vec<f32> {
    let wx = weights_1d(w, nw, antialias);
    let wy = weights_1d(h, nh, antialias);
    // Horizontal pass: h x nw.
    let mut tmp = vec![0.0f32; h * nw * channels];
    for y in 0..h {
        for (x, (start, ws)) in wx.iter().enumerate() {
            for c in 0..channels {
                let mut acc = 0.0f32;
                for (k, wk) in ws.iter().enumerate() {
                    acc += wk * src[(y * w + start + k) * channels + c];
                }
                tmp[(y * nw + x) * channels + c] = acc;
            }
        }
    }
    let mut out = vec![0.0f32; nh * nw * channels];
    for (y, (start, ws)) in wy.iter().enumerate() {
        for x in 0..nw {
            for c in 0..channels {
                let mut acc = 0.0f32;
                for (k, wk) in ws.iter().enumerate() {
                    acc += wk * tmp[((start + k) * nw + x) * channels + c];
                }
                out[(y * nw + x) * channels + c] = acc;
            }
        }
    }
    out
}

/// For each output index, the first input index and the normalised weights.
fn weights_1d(n_in: usize, n_out: usize, antialias: bool) -> Vec<(usize, Vec<f32>)> {
    let scale = n_in as f64 / n_out as f64;
    let support = if antialias && scale > 1.0 { scale } else { 1.0 };
    (0..n_out)
        .map(|i| {
            let center = (i as f64 + 0.5) * scale;
            if !(antialias && scale > 1.0) {
                // Plain bilinear with clamped edges.
                let s = (center - 0.5).max(0.0);
                let i0 = (s.floor() as usize).min(n_in - 1);
                let i1 = (i0 + 1).min(n_in - 1);
                let t = (s - i0 as f64) as f32;
                return if i1 == i0 {
                    (i0, vec![1.0])
                } else {
                    (i0, vec![1.0 - t, t])
                };
            }
            let lo = ((center - support).floor().max(0.0)) as usize;
            let hi = ((center + support).ceil() as usize).min(n_in);
            let mut ws: Vec<f64> = (lo..hi)
                .map(|j| (1.0 - ((j as f64 + 0.5 - center) / support).abs()).max(0.0))
                .collect();
            let total: f64 = ws.iter().sum();
            for v in &mut ws {
                *v /= total;
            }
            (lo, ws.into_iter().map(|v| v as f32).collect())
        })
        .collect()
}

/// An sRGB image (values in [0, 1]) to the network's input: 1 x 3 x H x W
/// in [-1, 1] at `sizes.padded`, resized with the antialiased triangle
/// filter in one pass straight to the processing size (StableNormal resizes
/// twice: Lanczos to `rounded`, then antialiased bilinear), padded by
/// replicating the last row and column.
pub fn image_tensor(
    image: &Grid<[f32; 3]>,
    params: &PreprocessParams,
    device: &Device,
) -> Result<(Tensor, Sizes), StableNormalError> {
    let sizes = params.sizes(image.width(), image.height())?;
    let src: Vec<f32> = image.as_slice().iter().flat_map(|p| *p).collect();
    if src.iter().any(|v| !v.is_finite()) {
        return Err(StableNormalError::Input(
            "the image has non-finite pixels".into(),
        ));
    }
    let (pw, ph) = sizes.processing;
    let resized = resize_bilinear(&src, image.width(), image.height(), 3, pw, ph, true);
    let (qw, qh) = sizes.padded;
    let mut chw = vec![0.0f32; 3 * qw * qh];
    for y in 0..qh {
        let sy = y.min(ph - 1);
        for x in 0..qw {
            let sx = x.min(pw - 1);
            for c in 0..3 {
                let v = resized[(sy * pw + sx) * 3 + c].clamp(0.0, 1.0);
                chw[(c * qh + y) * qw + x] = 2.0 * v - 1.0;
            }
        }
    }
    Ok((Tensor::from_vec(chw, (1, 3, qh, qw), device)?, sizes))
}

/// The normalised network output (1 x 3 x padded) back to a normal map at
/// the input size in relief's camera frame (x right, y down, z forward:
/// StableNormal's (x, y, z) becomes (x, -y, -z)): unpadded, resized with
/// plain bilinear, normalised again.
pub fn normal_map(output: &Tensor, sizes: &Sizes) -> Result<NormalMap, StableNormalError> {
    let (qw, qh) = sizes.padded;
    if output.dims() != [1, 3, qh, qw] {
        return Err(StableNormalError::Input(format!(
            "the network output has shape {:?}, expected [1, 3, {qh}, {qw}]",
            output.dims()
        )));
    }
    let chw: Vec<f32> = output.flatten_all()?.to_vec1()?;
    let (pw, ph) = sizes.processing;
    let mut hwc = vec![0.0f32; pw * ph * 3];
    for y in 0..ph {
        for x in 0..pw {
            for c in 0..3 {
                hwc[(y * pw + x) * 3 + c] = chw[(c * qh + y) * qw + x];
            }
        }
    }
    let (w, h) = sizes.input;
    let resized = resize_bilinear(&hwc, pw, ph, 3, w, h, false);
    let data = resized
        .chunks_exact(3)
        .map(|p| {
            let (x, y, z) = (p[0] as f64, p[1] as f64, p[2] as f64);
            let n = (x * x + y * y + z * z).sqrt();
            if n > 1e-6 && n.is_finite() {
                [x / n, -y / n, -z / n]
            } else {
                [f64::NAN; 3]
            }
        })
        .collect();
    Ok(NormalMap::from_vec(w, h, data).expect("sizes match"))
}
