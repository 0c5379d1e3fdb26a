# The resolved `config.yaml` that G-HOP's `train_3dprior` writes next to `checkpoints/`
# (OmegaConf.save(cfg, resolve=True)), reconstructed from the official repository's
# ddpm3d/configs (train_3dprior.yaml with model/loih, first_stage/vq-f4,
# hand_field/distance); environment and data paths shortened. Not a released file.
environment:
  output: /output
model:
  model: LatentObjIdtyHand
  module: ddpm3d.hoi3d_model
  grad_clip: 10.0
  first_stage:
    ckpt_path: /output/ae_hand_field/x4_vq-f4_none_z3/checkpoints/last.ckpt
  diffuse:
    diffusion_steps: 1000
    noise_schedule: linear
    timestep_respacing: ''
  resblock_updown: true
  cache_text_emb: false
  text_ctx: 128
  disable_transformer: false
  freeze_transformer: true
  freeze_diffusion: false
  hand:
    params:
      dummy: 0
  unet:
    params:
      image_size: 64
      in_channels: 3
      model_channels: 64
      out_channels: 3
      num_res_blocks: 3
      attention_resolutions:
      - 4
      - 2
      dropout: 0.1
      channel_mult:
      - 1
      - 2
      - 3
      num_heads: 8
      num_head_channels: 64
      num_heads_upsample: -1
      use_scale_shift_norm: true
      dims: 3
      use_spatial_transformer: true
      context_dim: 768
      legacy: false
      transformer_depth: 1
hand_field:
  name: distance
  tsdf: 0.12
  std: 0.12
  ndim: 20
first_stage:
  name: vq-f4
  target: ddpm3d.models.autoencoder.VQModel
  params:
    embed_dim: 3
    n_embed: 8192
    monitor: val/loss_rec
    ddconfig:
      double_z: false
      z_channels: 3
      resolution: 64
      in_channels: 1
      out_ch: 1
      ch: 64
      ch_mult:
      - 1
      - 2
      - 4
      num_res_blocks: 1
      attn_resolutions: []
      dropout: 0.0
ndim: 3
lib: lib
cat_level: true
uncond_image: false
text:
  module: ddpm3d.models.encoder
  model: CLIPPooledEmbedder
  target: ddpm3d.models.encoder.CLIPPooledEmbedder
  params:
    dummy: 0
  ndim: 768
  activate: true
norm_latent: false
std_latent: 0.1
tsdf_hand: 0.12
std_hand: 0.12
field: distance
side_x: 64
side_y: 64
uncond_p: 0.2
legacy_unet: false
test_guidance_scale: 4
sample_respacing: '100'
seed: 123
