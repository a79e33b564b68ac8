//! The VAE (diffusers `AutoencoderKL`): an encoder that returns the latent
//! distribution's mean (YOSO encodes with `latent_dist.mode()`, which
//! candle's `AutoEncoderKL` keeps private) and the decoder. Both are
//! assembled from the SD blocks in [`crate::sd`] the way candle-transformers'
//! own `vae.rs` assembles them, with diffusers' key names.

use crate::sd::unet_2d_blocks::{
    DownEncoderBlock2D, DownEncoderBlock2DConfig, UNetMidBlock2D, UNetMidBlock2DConfig,
    UpDecoderBlock2D, UpDecoderBlock2DConfig,
};
use candle_core::Tensor;
use candle_nn::VarBuilder;

use crate::VaeConfig;

const VAE_EPS: f64 = 1e-6;

fn conv3(vb: VarBuilder, c_in: usize, c_out: usize) -> candle_core::Result<candle_nn::Conv2d> {
    let cfg = candle_nn::Conv2dConfig {
        padding: 1,
        ..Default::default()
    };
    candle_nn::conv2d(c_in, c_out, 3, cfg, vb)
}

fn mid_block(
    vb: VarBuilder,
    channels: usize,
    groups: usize,
) -> candle_core::Result<UNetMidBlock2D> {
    let cfg = UNetMidBlock2DConfig {
        resnet_eps: VAE_EPS,
        output_scale_factor: 1.0,
        attn_num_head_channels: None,
        resnet_groups: Some(groups),
        ..Default::default()
    };
    UNetMidBlock2D::new(vb, channels, None, cfg)
}

/// The VAE encoder up to the latent mean, scaled by the VAE's scaling factor.
#[derive(Debug)]
pub struct VaeEncoder {
    conv_in: candle_nn::Conv2d,
    down_blocks: Vec<DownEncoderBlock2D>,
    mid_block: UNetMidBlock2D,
    conv_norm_out: candle_nn::GroupNorm,
    conv_out: candle_nn::Conv2d,
    quant_conv: Option<candle_nn::Conv2d>,
    latent_channels: usize,
    scaling_factor: f64,
}

impl VaeEncoder {
    /// Builds the encoder from the VAE's weights (`vb` at the VAE's root).
    pub fn new(vb: VarBuilder, cfg: &VaeConfig) -> candle_core::Result<Self> {
        let enc = vb.pp("encoder");
        let ch = &cfg.block_out_channels;
        let conv_in = conv3(enc.pp("conv_in"), cfg.in_channels, ch[0])?;
        let mut down_blocks = Vec::with_capacity(ch.len());
        for i in 0..ch.len() {
            let block_cfg = DownEncoderBlock2DConfig {
                num_layers: cfg.layers_per_block,
                resnet_eps: VAE_EPS,
                resnet_groups: cfg.norm_num_groups,
                add_downsample: i + 1 < ch.len(),
                downsample_padding: 0,
                ..Default::default()
            };
            let c_in = if i > 0 { ch[i - 1] } else { ch[0] };
            down_blocks.push(DownEncoderBlock2D::new(
                enc.pp("down_blocks").pp(i),
                c_in,
                ch[i],
                block_cfg,
            )?);
        }
        let last = *ch.last().expect("config checked non-empty");
        let mid_block = mid_block(enc.pp("mid_block"), last, cfg.norm_num_groups)?;
        let conv_norm_out =
            candle_nn::group_norm(cfg.norm_num_groups, last, VAE_EPS, enc.pp("conv_norm_out"))?;
        let conv_out = conv3(enc.pp("conv_out"), last, 2 * cfg.latent_channels)?;
        let quant_conv = if cfg.use_quant_conv {
            let l2 = 2 * cfg.latent_channels;
            Some(candle_nn::conv2d(
                l2,
                l2,
                1,
                Default::default(),
                vb.pp("quant_conv"),
            )?)
        } else {
            None
        };
        Ok(Self {
            conv_in,
            down_blocks,
            mid_block,
            conv_norm_out,
            conv_out,
            quant_conv,
            latent_channels: cfg.latent_channels,
            scaling_factor: cfg.scaling_factor,
        })
    }

    /// `image` (N x 3 x H x W in [-1, 1], H and W multiples of the VAE's
    /// downsampling) to the scaled latent mean (N x 4 x H/8 x W/8):
    /// `latent_dist.mode() * scaling_factor`.
    pub fn encode_mean(&self, image: &Tensor) -> candle_core::Result<Tensor> {
        let mut xs = image.apply(&self.conv_in)?;
        for block in &self.down_blocks {
            xs = xs.apply(block)?;
        }
        let xs = self
            .mid_block
            .forward(&xs, None)?
            .apply(&self.conv_norm_out)?;
        let mut xs = candle_nn::ops::silu(&xs)?.apply(&self.conv_out)?;
        if let Some(q) = &self.quant_conv {
            xs = xs.apply(q)?;
        }
        xs.narrow(1, 0, self.latent_channels)? * self.scaling_factor
    }
}

/// The VAE decoder, taking scaled latents.
#[derive(Debug)]
pub struct VaeDecoder {
    post_quant_conv: Option<candle_nn::Conv2d>,
    conv_in: candle_nn::Conv2d,
    mid_block: UNetMidBlock2D,
    up_blocks: Vec<UpDecoderBlock2D>,
    conv_norm_out: candle_nn::GroupNorm,
    conv_out: candle_nn::Conv2d,
    scaling_factor: f64,
}

impl VaeDecoder {
    /// Builds the decoder from the VAE's weights (`vb` at the VAE's root).
    pub fn new(vb: VarBuilder, cfg: &VaeConfig) -> candle_core::Result<Self> {
        let dec = vb.pp("decoder");
        let ch: Vec<usize> = cfg.block_out_channels.iter().rev().copied().collect();
        let post_quant_conv = if cfg.use_post_quant_conv {
            let l = cfg.latent_channels;
            Some(candle_nn::conv2d(
                l,
                l,
                1,
                Default::default(),
                vb.pp("post_quant_conv"),
            )?)
        } else {
            None
        };
        let conv_in = conv3(dec.pp("conv_in"), cfg.latent_channels, ch[0])?;
        let mid_block = mid_block(dec.pp("mid_block"), ch[0], cfg.norm_num_groups)?;
        let mut up_blocks = Vec::with_capacity(ch.len());
        for i in 0..ch.len() {
            let block_cfg = UpDecoderBlock2DConfig {
                num_layers: cfg.layers_per_block + 1,
                resnet_eps: VAE_EPS,
                resnet_groups: cfg.norm_num_groups,
                add_upsample: i + 1 < ch.len(),
                ..Default::default()
            };
            let c_in = if i > 0 { ch[i - 1] } else { ch[0] };
            up_blocks.push(UpDecoderBlock2D::new(
                dec.pp("up_blocks").pp(i),
                c_in,
                ch[i],
                block_cfg,
            )?);
        }
        let first = cfg.block_out_channels[0];
        let conv_norm_out =
            candle_nn::group_norm(cfg.norm_num_groups, first, VAE_EPS, dec.pp("conv_norm_out"))?;
        let conv_out = conv3(dec.pp("conv_out"), first, cfg.out_channels)?;
        Ok(Self {
            post_quant_conv,
            conv_in,
            mid_block,
            up_blocks,
            conv_norm_out,
            conv_out,
            scaling_factor: cfg.scaling_factor,
        })
    }

    /// A scaled latent (as [`VaeEncoder::encode_mean`] returns) to the image:
    /// `vae.decode(latent / scaling_factor)`.
    pub fn decode(&self, latent: &Tensor) -> candle_core::Result<Tensor> {
        let mut xs = (latent / self.scaling_factor)?;
        if let Some(q) = &self.post_quant_conv {
            xs = xs.apply(q)?;
        }
        let mut xs = self.mid_block.forward(&xs.apply(&self.conv_in)?, None)?;
        for block in &self.up_blocks {
            xs = xs.apply(block)?;
        }
        let xs = xs.apply(&self.conv_norm_out)?;
        candle_nn::ops::silu(&xs)?.apply(&self.conv_out)
    }
}
