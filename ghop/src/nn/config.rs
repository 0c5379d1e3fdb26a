//! Every size of the G-HOP networks, with the official preset (the released weights) and
//! a small preset that trains on a 2-core CPU. Serialisable to JSON (shipped next to
//! trained weights so that they can be rebuilt exactly).

use serde::{Deserialize, Serialize};

/// How the UNet down/up-samples between levels.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Resample {
    /// Stride 2 along all three axes / x2 nearest along all three (G-HOP: `legacy_unet: False`).
    Isotropic,
    /// Stride (1, 2, 2) / x(1, 2, 2) nearest: SDFusion's legacy 3D UNet (`legacy_unet: True`).
    Anisotropic,
}

/// Activation before the VQ-VAE encoder's / decoder's `conv_out`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OutActivation {
    /// Exact (erf) GELU, the official choice (`activ: gelu`).
    Gelu,
    /// x * sigmoid(x).
    Swish,
}

/// The denoising 3D UNet (SDFusion / latent-diffusion `UNet3DModel` with spatial
/// transformers), `glide_model.*` in the checkpoint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct UNetConfig {
    /// Input channels: 3 latent object channels + 20 skeletal-distance channels.
    pub in_channels: usize,
    /// Output channels (epsilon prediction, same layout as the input).
    pub out_channels: usize,
    /// Spatial side of the grid the network runs on (16 officially); informational, the
    /// network is fully convolutional but the side must be divisible by 2^(levels-1).
    pub grid_size: usize,
    /// Base channel count.
    pub model_channels: usize,
    /// Channel multiplier per level; one downsampling between consecutive levels.
    pub channel_mult: Vec<usize>,
    /// Residual blocks per level on the way down (the way up has one more).
    pub num_res_blocks: usize,
    /// Downsampling factors (1, 2, 4, ...) at which a spatial transformer follows each
    /// residual block. The middle block always has one.
    pub attention_resolutions: Vec<usize>,
    /// Channels per attention head (heads = channels / head_channels).
    pub num_head_channels: usize,
    /// Dropout in the residual blocks (training only).
    pub dropout: f64,
    /// Dimension of the cross-attention context token(s).
    pub context_dim: usize,
    /// Basic transformer blocks per spatial transformer.
    pub transformer_depth: usize,
    /// Feed-forward (GEGLU) width multiplier.
    pub ff_mult: usize,
    /// FiLM-like conditioning: GroupNorm(h) * (1 + scale) + shift.
    pub use_scale_shift_norm: bool,
    /// Down/up-sampling geometry.
    pub resample: Resample,
    /// Width of the sinusoidal timestep embedding (model_channels officially).
    pub time_sinusoid_dim: usize,
    /// Width of the timestep MLP (4 * model_channels officially).
    pub time_embed_dim: usize,
    /// Groups of every GroupNorm (32 officially).
    pub norm_groups: usize,
    /// Epsilon of the residual blocks' and output GroupNorms (torch default 1e-5).
    pub norm_eps: f64,
    /// Epsilon of the spatial transformers' input GroupNorm (1e-6 in the official code).
    pub transformer_norm_eps: f64,
    /// Epsilon of the transformer LayerNorms (torch default 1e-5).
    pub layer_norm_eps: f64,
}

/// The first-stage VQ-VAE (taming-transformers `VQModel` in 3D), `ae.model.*`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VqVaeConfig {
    /// Channels of the encoded grid (1: the object SDF).
    pub in_channels: usize,
    /// Channels of the decoded grid.
    pub out_ch: usize,
    /// Side of the input grid (64).
    pub resolution: usize,
    /// Base channel count.
    pub ch: usize,
    /// Channel multiplier per level; x2 downsampling between consecutive levels.
    pub ch_mult: Vec<usize>,
    /// Residual blocks per level (encoder and decoder alike, as in G-HOP's fork).
    pub num_res_blocks: usize,
    /// Resolutions (sides) with attention after each residual block; empty officially.
    pub attn_resolutions: Vec<usize>,
    /// Whether the middle has the single-head attention block between its two residual
    /// blocks (true officially; the small preset drops it to keep CPU training cheap).
    pub mid_attention: bool,
    /// Dropout in the residual blocks (0 officially).
    pub dropout: f64,
    /// Encoder output / decoder input channels.
    pub z_channels: usize,
    /// Codebook vector dimension (quant_conv maps z_channels -> embed_dim).
    pub embed_dim: usize,
    /// Codebook size.
    pub n_embed: usize,
    /// Encoder emits 2 * z_channels (mean and log-variance) when true.
    pub double_z: bool,
    /// Strided-conv downsampling / conv after nearest upsampling (else average pool /
    /// plain nearest upsampling).
    pub resamp_with_conv: bool,
    /// GroupNorm epsilon (1e-6). Groups follow the official rule: 32, or channels/4 when
    /// channels <= 32, or 30 when 32 does not divide the channels.
    pub norm_eps: f64,
    /// Activation before `conv_out`.
    pub out_activation: OutActivation,
    /// Commitment weight of the quantiser loss.
    pub beta: f64,
}

/// Both G-HOP networks and how the interaction grid's channels are scaled for them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GhopConfig {
    /// The denoiser.
    pub unet: UNetConfig,
    /// The first stage; `None`: the object channel is the `n`-frame SDF itself, averaged
    /// from 64^3 down to 16^3 (the small preset: no VQ-VAE to train).
    pub vqvae: Option<VqVaeConfig>,
    /// The skeletal field enters the network as `(field - mean) / std`: raw (0, 1)
    /// officially (`norm_latent: False` in the official training configuration); the
    /// small preset maps the field's range [0, 0.12] onto [-1, 1], as loud as the noise.
    #[serde(default = "default_field_norm")]
    pub field_norm: [f64; 2],
}

fn default_field_norm() -> [f64; 2] {
    [0.0, 1.0]
}

impl UNetConfig {
    /// The released G-HOP denoiser (~47.3M parameters).
    pub fn official() -> Self {
        Self {
            in_channels: 23,
            out_channels: 23,
            grid_size: 16,
            model_channels: 64,
            channel_mult: vec![1, 2, 3],
            num_res_blocks: 3,
            attention_resolutions: vec![4, 2],
            num_head_channels: 64,
            dropout: 0.1,
            context_dim: 768,
            transformer_depth: 1,
            ff_mult: 4,
            use_scale_shift_norm: true,
            resample: Resample::Isotropic,
            time_sinusoid_dim: 64,
            time_embed_dim: 256,
            norm_groups: 32,
            norm_eps: 1e-5,
            transformer_norm_eps: 1e-6,
            layer_norm_eps: 1e-5,
        }
    }

    /// A CPU-trainable denoiser on 1 object + 20 hand channels: 16 base channels, two
    /// levels (16^3, 8^3), one residual block per level, a transformer at 8^3 and in the
    /// middle, 384-d context (all-MiniLM-L6-v2 sentence embeddings), GroupNorm(8).
    /// Measured on 2 CPU threads: forward 0.37 s at batch 2, a training step of batch 8
    /// 6-10 s; the 32-channel variant is 3.5x slower.
    pub fn small() -> Self {
        Self {
            in_channels: 21,
            out_channels: 21,
            grid_size: 16,
            model_channels: 16,
            channel_mult: vec![1, 2],
            num_res_blocks: 1,
            attention_resolutions: vec![2],
            num_head_channels: 16,
            dropout: 0.1,
            context_dim: 384,
            transformer_depth: 1,
            ff_mult: 4,
            use_scale_shift_norm: true,
            resample: Resample::Isotropic,
            time_sinusoid_dim: 16,
            time_embed_dim: 64,
            norm_groups: 8,
            norm_eps: 1e-5,
            transformer_norm_eps: 1e-6,
            layer_norm_eps: 1e-5,
        }
    }
}

impl VqVaeConfig {
    /// The released first stage (`vq-f4`, ~26.3M parameters): 64^3 x 1 -> 16^3 x 3.
    pub fn official() -> Self {
        Self {
            in_channels: 1,
            out_ch: 1,
            resolution: 64,
            ch: 64,
            ch_mult: vec![1, 2, 4],
            num_res_blocks: 1,
            attn_resolutions: vec![],
            mid_attention: true,
            dropout: 0.0,
            z_channels: 3,
            embed_dim: 3,
            n_embed: 8192,
            double_z: false,
            resamp_with_conv: true,
            norm_eps: 1e-6,
            out_activation: OutActivation::Gelu,
            beta: 0.25,
        }
    }

    /// A CPU-trainable first stage with the same interface (64^3 x 1 -> 16^3 x 3):
    /// 16 base channels, multipliers [1, 2, 4], no middle attention (a 4096-token
    /// attention is the costliest part on CPU), 1024 codes.
    pub fn small() -> Self {
        Self {
            ch: 16,
            mid_attention: false,
            n_embed: 1024,
            ..Self::official()
        }
    }

    /// Downsampling factor of the encoder (4 for three levels).
    pub fn downsample_factor(&self) -> usize {
        1 << (self.ch_mult.len().saturating_sub(1))
    }
}

impl GhopConfig {
    /// The released G-HOP networks.
    pub fn official() -> Self {
        Self {
            unet: UNetConfig::official(),
            vqvae: Some(VqVaeConfig::official()),
            field_norm: default_field_norm(),
        }
    }

    /// The configuration graspbench trains on CPU: the small UNet directly on the 16^3
    /// SDF (1 object + 20 hand channels), no VQ-VAE.
    pub fn small() -> Self {
        Self {
            unet: UNetConfig::small(),
            vqvae: None,
            field_norm: [0.06, 0.06],
        }
    }

    /// Object channels of the interaction grid (the VQ-VAE's latent width, or 1).
    pub fn object_channels(&self) -> usize {
        self.vqvae.as_ref().map_or(1, |v| v.embed_dim)
    }

    /// JSON text of this configuration.
    pub fn to_json(&self) -> serde_json::Result<String> {
        serde_json::to_string_pretty(self)
    }

    /// Parse a configuration from JSON text.
    pub fn from_json(text: &str) -> serde_json::Result<Self> {
        serde_json::from_str(text)
    }
}

/// Reading the official training run's `config.yaml` (the OmegaConf dump, resolved,
/// that `load_from_checkpoint` builds the model from).
impl GhopConfig {
    /// The networks a `config.yaml` of G-HOP's `train_3dprior` describes: the UNet from
    /// `model.unet.params` (its channels set, as `LatentObjIdtyHand` does at run time, to
    /// the first stage's `embed_dim` + `hand_field.ndim`; the dump keeps the
    /// placeholder), the VQ-VAE from `first_stage.params`, the grid side from `side_x`
    /// and the downsampling, `legacy_unet` (true when absent, as the code reads it). What graspbench does not implement (another
    /// text encoder, `norm_latent: True`, a 2D UNet, no spatial transformer) is refused,
    /// naming the key.
    pub fn from_official_yaml(text: &str) -> anyhow::Result<GhopConfig> {
        use anyhow::{bail, Context};
        use yaml_rust2::Yaml;
        let docs = yaml_rust2::YamlLoader::load_from_str(text).context("not YAML")?;
        let root = docs.first().context("an empty YAML file")?;
        let at = |path: &str| -> anyhow::Result<&Yaml> {
            let mut y = root;
            for k in path.split('.') {
                y = &y[k];
            }
            if y.is_badvalue() {
                bail!("no `{path}`");
            }
            Ok(y)
        };
        let uint = |path: &str| -> anyhow::Result<usize> {
            at(path)?
                .as_i64()
                .and_then(|v| usize::try_from(v).ok())
                .with_context(|| format!("`{path}` is not a non-negative integer"))
        };
        let float = |path: &str| -> anyhow::Result<f64> {
            let y = at(path)?;
            y.as_f64()
                .or_else(|| y.as_i64().map(|v| v as f64))
                .with_context(|| format!("`{path}` is not a number"))
        };
        let boolean = |path: &str| -> anyhow::Result<bool> {
            at(path)?
                .as_bool()
                .with_context(|| format!("`{path}` is not true/false"))
        };
        let uints = |path: &str| -> anyhow::Result<Vec<usize>> {
            at(path)?
                .as_vec()
                .with_context(|| format!("`{path}` is not a list"))?
                .iter()
                .map(|v| v.as_i64().and_then(|v| usize::try_from(v).ok()))
                .collect::<Option<Vec<_>>>()
                .with_context(|| format!("`{path}` is not a list of integers"))
        };
        let string = |path: &str| -> anyhow::Result<String> {
            Ok(at(path)?
                .as_str()
                .with_context(|| format!("`{path}` is not a string"))?
                .to_string())
        };

        let text_model = string("text.model")?;
        if text_model != "CLIPPooledEmbedder" {
            bail!("`text.model` is {text_model}: graspbench runs CLIPPooledEmbedder (CLIP ViT-L/14, pooled)");
        }
        if root["norm_latent"].as_bool() == Some(true) {
            bail!("`norm_latent: True`: graspbench runs the released model's raw latents (norm_latent False)");
        }
        let target = string("first_stage.target")?;
        if !target.ends_with("VQModel") {
            bail!("`first_stage.target` is {target}: graspbench's first stage is the VQ-VAE (VQModel)");
        }
        let u = "model.unet.params";
        if uint(&format!("{u}.dims"))? != 3 {
            bail!("`{u}.dims` is not 3: graspbench runs the 3D UNet");
        }
        if !boolean(&format!("{u}.use_spatial_transformer"))? {
            bail!("`{u}.use_spatial_transformer` is false: graspbench's UNet is text-conditioned");
        }
        let dd = "first_stage.params.ddconfig";
        let official_vq = VqVaeConfig::official();
        let vq = VqVaeConfig {
            in_channels: uint(&format!("{dd}.in_channels"))?,
            out_ch: uint(&format!("{dd}.out_ch"))?,
            resolution: uint(&format!("{dd}.resolution"))?,
            ch: uint(&format!("{dd}.ch"))?,
            ch_mult: uints(&format!("{dd}.ch_mult"))?,
            num_res_blocks: uint(&format!("{dd}.num_res_blocks"))?,
            attn_resolutions: uints(&format!("{dd}.attn_resolutions"))?,
            dropout: float(&format!("{dd}.dropout"))?,
            z_channels: uint(&format!("{dd}.z_channels"))?,
            double_z: boolean(&format!("{dd}.double_z"))?,
            embed_dim: uint("first_stage.params.embed_dim")?,
            n_embed: uint("first_stage.params.n_embed")?,
            ..official_vq
        };
        let channels = vq.embed_dim + uint("hand_field.ndim")?;
        let side = uint("side_x")?;
        let down = vq.downsample_factor();
        if side % down != 0 {
            bail!("`side_x` {side} is not divisible by the first stage's x{down}");
        }
        let model_channels = uint(&format!("{u}.model_channels"))?;
        let official = UNetConfig::official();
        let unet = UNetConfig {
            in_channels: channels,
            out_channels: channels,
            grid_size: side / down,
            model_channels,
            channel_mult: uints(&format!("{u}.channel_mult"))?,
            num_res_blocks: uint(&format!("{u}.num_res_blocks"))?,
            attention_resolutions: uints(&format!("{u}.attention_resolutions"))?,
            num_head_channels: uint(&format!("{u}.num_head_channels"))?,
            dropout: float(&format!("{u}.dropout"))?,
            context_dim: uint(&format!("{u}.context_dim"))?,
            transformer_depth: uint(&format!("{u}.transformer_depth"))?,
            use_scale_shift_norm: boolean(&format!("{u}.use_scale_shift_norm"))?,
            // `Text2GFUNet`: `cfg.get("legacy_unet", True)`.
            resample: if root["legacy_unet"].as_bool().unwrap_or(true) {
                Resample::Anisotropic
            } else {
                Resample::Isotropic
            },
            // The code ties the time embedding to the base width (model_channels -> x4).
            time_sinusoid_dim: model_channels,
            time_embed_dim: 4 * model_channels,
            ..official
        };
        Ok(GhopConfig {
            unet,
            vqvae: Some(vq),
            field_norm: default_field_norm(),
        })
    }
}
