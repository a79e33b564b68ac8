//! Weight files: diffusers safetensors behind a candle `VarBuilder` that
//! names the file and the tensor in every error and records which tensors a
//! model used, so that the ones it ignored (a ControlNet's zero-convs) can be
//! reported.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use candle_core::safetensors::MmapedSafetensors;
use candle_core::{DType, Device, Shape, Tensor};
use candle_nn::var_builder::SimpleBackend;
use candle_nn::VarBuilder;

use crate::StableNormalError;

/// The weight file names diffusers writes, in the order they are looked for
/// (the fp16 variant first: the published StableNormal folders hold only it).
pub const WEIGHT_FILES: [&str; 2] = [
    "diffusion_pytorch_model.fp16.safetensors",
    "diffusion_pytorch_model.safetensors",
];

/// One opened safetensors file.
pub struct WeightFile {
    path: PathBuf,
    tensors: MmapedSafetensors,
    used: Arc<Mutex<BTreeSet<String>>>,
}

impl WeightFile {
    /// Opens (memory-maps) `path` and checks its header.
    ///
    /// The file must not be modified while the returned value or a model
    /// built from it is alive (it is mapped, not copied).
    pub fn open(path: &Path) -> Result<Self, StableNormalError> {
        if !path.is_file() {
            return Err(StableNormalError::Folder {
                path: path.to_path_buf(),
                what: "no such weight file".into(),
            });
        }
        // SAFETY: the mapping is read-only; the caller is told not to modify
        // the file while models built from it are alive, the same contract
        // as every memory-mapped weight loader (candle, safetensors, torch).
        let tensors = unsafe { MmapedSafetensors::new(path) }.map_err(|e| {
            StableNormalError::Weights(format!(
                "{}: not a readable safetensors file ({}); is it truncated?",
                path.display(),
                message(&e)
            ))
        })?;
        Ok(Self {
            path: path.to_path_buf(),
            tensors,
            used: Arc::new(Mutex::new(BTreeSet::new())),
        })
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Every tensor name in the file, sorted.
    pub fn names(&self) -> Vec<String> {
        let mut names: Vec<String> = self.tensors.tensors().into_iter().map(|(n, _)| n).collect();
        names.sort();
        names
    }

    /// A shared record of the tensors loaded so far.
    pub fn used(&self) -> Arc<Mutex<BTreeSet<String>>> {
        Arc::clone(&self.used)
    }

    /// Loads one tensor by name (as `dtype`), naming the file when it is
    /// missing.
    pub fn load(&self, name: &str, dtype: DType) -> Result<Tensor, StableNormalError> {
        self.get_unchecked(name, dtype, &Device::Cpu)
            .map_err(|e| StableNormalError::Weights(message(&e)))
    }

    /// A `VarBuilder` over this file that converts every tensor to `dtype`
    /// on `device`.
    pub fn into_var_builder(self, dtype: DType, device: &Device) -> VarBuilder<'static> {
        VarBuilder::from_backend(Box::new(self), dtype, device.clone())
    }

    fn missing(&self, name: &str) -> candle_core::Error {
        candle_core::Error::Msg(format!("{}: missing tensor `{name}`", self.path.display()))
    }
}

impl SimpleBackend for WeightFile {
    fn get(
        &self,
        shape: Shape,
        name: &str,
        _: candle_nn::Init,
        dtype: DType,
        dev: &Device,
    ) -> candle_core::Result<Tensor> {
        let view = self.tensors.get(name).map_err(|_| self.missing(name))?;
        if view.shape() != shape.dims() {
            return Err(candle_core::Error::Msg(format!(
                "{}: tensor `{name}` has shape {:?}, the model needs {:?}",
                self.path.display(),
                view.shape(),
                shape.dims()
            )));
        }
        self.get_unchecked(name, dtype, dev)
    }

    fn get_unchecked(&self, name: &str, dtype: DType, dev: &Device) -> candle_core::Result<Tensor> {
        if self.tensors.get(name).is_err() {
            return Err(self.missing(name));
        }
        let tensor = self
            .tensors
            .load(name, dev)
            .and_then(|t| t.to_dtype(dtype))
            .map_err(|e| {
                candle_core::Error::Msg(format!(
                    "{}: cannot read tensor `{name}`: {}",
                    self.path.display(),
                    message(&e)
                ))
            })?;
        self.used
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .insert(name.to_string());
        Ok(tensor)
    }

    fn contains_tensor(&self, name: &str) -> bool {
        self.tensors.get(name).is_ok()
    }
}

/// A candle error's message without the backtrace candle appends when
/// `RUST_BACKTRACE` is set.
pub fn message(e: &candle_core::Error) -> String {
    let text = e.to_string();
    match text.find("\n   0: ") {
        Some(i) => text[..i].to_string(),
        None => text,
    }
}

/// The weight file of one component folder (`unet/`, `vae/`, `controlnet/`):
/// the fp16 variant if present, else the fp32 file.
pub fn component_weights(component_dir: &Path) -> Result<PathBuf, StableNormalError> {
    if !component_dir.is_dir() {
        return Err(StableNormalError::Folder {
            path: component_dir.to_path_buf(),
            what:
                "no such component folder (a diffusers model folder has unet/, vae/, controlnet/)"
                    .into(),
        });
    }
    WEIGHT_FILES
        .iter()
        .map(|f| component_dir.join(f))
        .find(|p| p.is_file())
        .ok_or_else(|| StableNormalError::Folder {
            path: component_dir.to_path_buf(),
            what: format!("holds neither {} nor {}", WEIGHT_FILES[0], WEIGHT_FILES[1]),
        })
}

/// What loading a component found: its file, how many tensors it held, and
/// the names of those the model did not use (reported, never required).
#[derive(Clone, Debug, PartialEq)]
pub struct ComponentReport {
    /// The weight file.
    pub file: PathBuf,
    /// Tensors in the file.
    pub tensors: usize,
    /// Tensors in the file the model did not load.
    pub ignored: Vec<String>,
}

impl ComponentReport {
    /// The report of `names` (all of a file's tensors) after a model used `used`.
    pub fn new(file: PathBuf, names: &[String], used: &BTreeSet<String>) -> Self {
        Self {
            file,
            tensors: names.len(),
            ignored: names
                .iter()
                .filter(|n| !used.contains(*n))
                .cloned()
                .collect(),
        }
    }
}

/// Writes `tensors` as a safetensors file (for tools and tests that make
/// model folders).
pub fn save(
    tensors: &std::collections::HashMap<String, Tensor>,
    path: &Path,
) -> Result<(), StableNormalError> {
    candle_core::safetensors::save(tensors, path).map_err(|e| StableNormalError::Folder {
        path: path.to_path_buf(),
        what: format!("cannot write ({})", message(&e)),
    })
}
