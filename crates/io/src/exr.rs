//! OpenEXR files: reading arbitrary float channels, writing a depth channel.

use std::path::Path;

use exr::prelude::{
    read, AnyChannel, AnyChannels, Encoding, FlatSamples, Image, Layer, LayerAttributes,
    ReadChannels, ReadLayers, SmallVec, WritableImage,
};
use relief_geom::DepthMap;

use crate::atomic::write_atomic;
use crate::error::{no_panic, read_bytes};
use crate::IoError;

/// One channel of an EXR layer, converted to f64.
#[derive(Debug)]
pub(crate) struct ExrChannel {
    /// Full channel name, e.g. `N.X`.
    pub name: String,
    /// True for half or float samples, false for unsigned integers.
    pub is_float: bool,
    /// Row-major samples.
    pub values: Vec<f64>,
}

/// One layer of an EXR file.
#[derive(Debug)]
pub(crate) struct ExrLayer {
    pub width: usize,
    pub height: usize,
    pub channels: Vec<ExrChannel>,
}

pub(crate) fn exr_error(path: &Path, problem: String) -> IoError {
    IoError::Exr {
        problem,
        path: path.to_path_buf(),
    }
}

/// The last component of a channel name after a '.', e.g. `X` for `N.X`.
pub(crate) fn suffix(name: &str) -> &str {
    name.rsplit('.').next().unwrap_or(name)
}

/// The part of a channel name before the last '.', empty if none.
pub(crate) fn prefix(name: &str) -> &str {
    name.rfind('.').map(|i| &name[..i]).unwrap_or("")
}

/// `"EXR has 2 channels (U, V)"`.
pub(crate) fn channel_list(layers: &[ExrLayer]) -> String {
    let names: Vec<&str> = layers
        .iter()
        .flat_map(|l| l.channels.iter().map(|c| c.name.as_str()))
        .collect();
    let plural = if names.len() == 1 { "" } else { "s" };
    format!(
        "EXR has {} channel{plural} ({})",
        names.len(),
        names.join(", ")
    )
}

/// Reads every layer (largest resolution level) of an EXR file.
pub(crate) fn read_exr_layers(path: &Path) -> Result<Vec<ExrLayer>, IoError> {
    let bytes = read_bytes(path)?;
    if bytes.len() < 4 || bytes[..4] != [0x76, 0x2f, 0x31, 0x01] {
        return Err(exr_error(
            path,
            "EXR magic number missing (the file is not an OpenEXR image)".to_string(),
        ));
    }
    let image = no_panic(
        || {
            read()
                .no_deep_data()
                .largest_resolution_level()
                .all_channels()
                .all_layers()
                .all_attributes()
                .from_buffered(std::io::Cursor::new(bytes))
                .map_err(|e| exr_error(path, format!("EXR is truncated or corrupt ({e})")))
        },
        |msg| {
            exr_error(
                path,
                format!("EXR is truncated or corrupt (decoder failed: {msg})"),
            )
        },
    )?;
    let mut layers = Vec::new();
    for layer in image.layer_data {
        let (width, height) = (layer.size.width(), layer.size.height());
        let mut channels = Vec::new();
        for ch in layer.channel_data.list {
            let name = ch.name.to_string();
            let (is_float, values): (bool, Vec<f64>) = match &ch.sample_data {
                FlatSamples::F16(v) => (true, v.iter().map(|x| x.to_f64()).collect()),
                FlatSamples::F32(v) => (true, v.iter().map(|&x| f64::from(x)).collect()),
                FlatSamples::U32(v) => (false, v.iter().map(|&x| f64::from(x)).collect()),
            };
            if values.len() != width * height {
                return Err(exr_error(
                    path,
                    format!(
                        "EXR channel {name} is subsampled ({} samples for {width} x {height} pixels), which relief does not read",
                        values.len()
                    ),
                ));
            }
            channels.push(ExrChannel {
                name,
                is_float,
                values,
            });
        }
        layers.push(ExrLayer {
            width,
            height,
            channels,
        });
    }
    Ok(layers)
}

/// Writes a depth map as a single-layer EXR with one float32 channel `Z`
/// (NaN kept, lossless ZIP compression). Atomic; read it back with
/// [`read_depth`](crate::read_depth).
pub fn write_depth_exr(path: &Path, depth: &DepthMap) -> Result<(), IoError> {
    if depth.is_empty() {
        return Err(IoError::bad_input(
            path,
            format!(
                "depth map of {} x {} has no pixels",
                depth.width(),
                depth.height()
            ),
        ));
    }
    let samples: Vec<f32> = depth.as_slice().iter().map(|&d| d as f32).collect();
    let channel = AnyChannel::new("Z", FlatSamples::F32(samples));
    let layer = Layer::new(
        (depth.width(), depth.height()),
        LayerAttributes::default(),
        Encoding::SMALL_LOSSLESS,
        AnyChannels::sort(SmallVec::from_vec(vec![channel])),
    );
    let image = Image::from_layer(layer);
    write_atomic(path, |w| {
        // One thread: the exr crate would build a thread pool of its own for
        // every file (15 ms for a 512 x 612 map here), and callers write
        // several files side by side anyway.
        image
            .write()
            .non_parallel()
            .to_buffered(w)
            .map_err(|e| std::io::Error::other(format!("EXR encoder: {e}")))
    })
}

/// Writes a camera-frame normal map as a single-layer EXR with float32
/// channels `R`, `G`, `B` holding the normal in the file frame `frame`
/// (zeros outside `mask` and where a normal is not finite, as the `.npy`
/// writer), lossless ZIP compression. Atomic; read it back with
/// [`read_normal_map`](crate::read_normal_map).
pub fn write_normals_exr(
    path: &Path,
    normals: &relief_geom::NormalMap,
    mask: &relief_geom::Mask,
    frame: relief_geom::NormalFrame,
) -> Result<(), IoError> {
    if normals.is_empty() || normals.size() != mask.size() {
        return Err(IoError::bad_input(
            path,
            format!(
                "normal map of {} x {} with a mask of {} x {}",
                normals.width(),
                normals.height(),
                mask.width(),
                mask.height()
            ),
        ));
    }
    let mut planes = [Vec::new(), Vec::new(), Vec::new()];
    for (n, &inside) in normals.as_slice().iter().zip(mask.as_slice()) {
        let v = frame.from_camera(*n);
        let v = if inside && v.iter().all(|c| c.is_finite()) {
            v
        } else {
            [0.0; 3]
        };
        for c in 0..3 {
            planes[c].push(v[c] as f32);
        }
    }
    let [r, g, b] = planes;
    let channels = vec![
        AnyChannel::new("R", FlatSamples::F32(r)),
        AnyChannel::new("G", FlatSamples::F32(g)),
        AnyChannel::new("B", FlatSamples::F32(b)),
    ];
    let layer = Layer::new(
        (normals.width(), normals.height()),
        LayerAttributes::default(),
        Encoding::SMALL_LOSSLESS,
        AnyChannels::sort(SmallVec::from_vec(channels)),
    );
    let image = Image::from_layer(layer);
    write_atomic(path, |w| {
        image
            .write()
            .non_parallel()
            .to_buffered(w)
            .map_err(|e| std::io::Error::other(format!("EXR encoder: {e}")))
    })
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::test_util::temp_dir;

    /// Writes an EXR with the given float32 channels (name, values).
    pub(crate) fn write_exr_channels(
        path: &Path,
        width: usize,
        height: usize,
        channels: &[(&str, Vec<f32>)],
    ) {
        let list: Vec<AnyChannel<FlatSamples>> = channels
            .iter()
            .map(|(n, v)| AnyChannel::new(*n, FlatSamples::F32(v.clone())))
            .collect();
        let layer = Layer::new(
            (width, height),
            LayerAttributes::default(),
            Encoding::FAST_LOSSLESS,
            AnyChannels::sort(SmallVec::from_vec(list)),
        );
        Image::from_layer(layer).write().to_file(path).unwrap();
    }

    #[test]
    fn names_split_at_last_dot() {
        assert_eq!(suffix("N.X"), "X");
        assert_eq!(suffix("normal.x"), "x");
        assert_eq!(suffix("R"), "R");
        assert_eq!(prefix("a.b.Z"), "a.b");
        assert_eq!(prefix("Z"), "");
    }

    #[test]
    fn not_an_exr_errors() {
        let dir = temp_dir("exr-magic");
        let path = dir.join("x.exr");
        std::fs::write(&path, b"not an exr").unwrap();
        let err = read_exr_layers(&path).unwrap_err().to_string();
        assert!(err.starts_with("EXR magic number missing"), "{err}");
        // A valid file cut short.
        write_exr_channels(&path, 8, 8, &[("Z", vec![1.5; 64])]);
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
        let err = read_exr_layers(&path).unwrap_err().to_string();
        assert!(err.starts_with("EXR is truncated or corrupt"), "{err}");
        assert!(err.ends_with(&path.display().to_string()));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
