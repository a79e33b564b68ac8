//! Stable Diffusion's UNet and VAE blocks, vendored from candle-transformers
//! 0.11.1 so that only candle-core and candle-nn are built, with two fixes
//! for parity with diffusers (see each file's header): the exact GELU in the
//! transformer feed-forward, and the configured group count in every resnet.

pub mod attention;
pub mod embeddings;
pub mod resnet;
pub mod unet_2d;
pub mod unet_2d_blocks;
