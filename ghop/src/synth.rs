//! G-HOP grasp synthesis (`shared/GHOP.md`, "Grasp synthesis"): score distillation of
//! the prior into an object -> hand transform and an articulation, the ranking score,
//! and refinement on the real mesh. Registered as the generator `ghop`.

use std::sync::OnceLock;

use candle_core::{DType, Device, Tensor, Var};
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use harness::generate::{GenerateOptions, GraspGenerator, Prepared, Target};
use harness::grasp::{GraspRecord, HandSpec};
use harness::mesh::Vec3;
use harness::placement::SignedDistance;
use harness::rng::SplitMix64;
use harness::Pose;
use harness::Side;
use harness::{Error, Result};

use crate::diffusion::{seeded_noise, Denoiser, Guided, GUIDANCE};
use crate::fit::frame_centre;
use crate::grid::{object_sdf_tensor, Normalisation, N_SCALE, SDF_RES};
use crate::hand::{matrix_to_6d, rotation_6d};
use crate::interaction;
use crate::prior::{max_step, rank_scores, sds_loss, Prior};

/// Synthesis settings (GHOP.md's by default).
#[derive(Clone, Debug)]
pub struct SynthOptions {
    /// SDS iterations (500).
    pub iterations: usize,
    /// AdamW learning rate, cosine-decayed to `lr_end`.
    pub lr: f64,
    pub lr_end: f64,
    /// Classifier-free guidance scale and channels.
    pub guidance: f64,
    pub guided: Guided,
    /// Smallest respaced step drawn (25).
    pub min_step: usize,
    /// Refinement steps on the real mesh (101; 0 = `--no-refine`).
    pub refine_steps: usize,
    /// Ranking: respaced indices (all 100) and noise draws per index (5).
    pub rank_steps: Vec<usize>,
    pub rank_draws: usize,
    /// Where the prior runs, as [`crate::device`] names it (the refinement on the mesh
    /// is always on the CPU).
    pub device: String,
    /// Grasps of an object synthesised together, in one batch through the prior
    /// ([`default_batch`]). Each keeps its own seed, noise and steps, so a grasp is the
    /// one it would be alone, up to the float rounding of the batched network.
    pub batch: usize,
}

/// Grasps per batch on a device: 1 on the CPU (a batch buys nothing there: the shipped
/// prior's pass costs about the same per sample at batch 1 and 5, and one grasp per core
/// keeps every core busy), 8 on a GPU.
pub fn default_batch(device: &str) -> usize {
    if device == "cpu" {
        1
    } else {
        8
    }
}

impl Default for SynthOptions {
    fn default() -> Self {
        SynthOptions {
            iterations: 500,
            lr: 1e-2,
            lr_end: 1e-4,
            guidance: GUIDANCE,
            guided: Guided::All,
            min_step: 25,
            refine_steps: 101,
            rank_steps: (0..100).collect(),
            rank_draws: 5,
            device: "cpu".into(),
            batch: 1,
        }
    }
}

/// The `ghop` generator over a prior (the shipped one unless `--weights`).
pub struct Ghop {
    prior: OnceLock<std::result::Result<Prior, String>>,
    weights: Option<std::path::PathBuf>,
    pub options: SynthOptions,
}

impl Ghop {
    pub fn new(weights: Option<std::path::PathBuf>, options: SynthOptions) -> Ghop {
        Ghop {
            prior: OnceLock::new(),
            weights,
            options,
        }
    }

    fn prior(&self) -> Result<&Prior> {
        self.prior
            .get_or_init(|| {
                let r = crate::device(&self.options.device).and_then(|dev| match &self.weights {
                    Some(w) => Prior::load(w, &dev),
                    None => Prior::shipped(&dev),
                });
                r.map_err(|e| format!("{e:#}"))
            })
            .as_ref()
            .map_err(|e| Error::input(format!("G-HOP prior: {e}")))
    }
}

impl GraspGenerator for Ghop {
    fn name(&self) -> &'static str {
        "ghop"
    }

    fn summary(&self) -> &'static str {
        "G-HOP: score distillation from the hand-object diffusion prior, ranked, refined on the mesh"
    }

    fn needs(&self) -> &'static str {
        "nothing (the shipped small prior); --weights for others"
    }

    fn prepare(&self, target: &Target) -> Result<Box<dyn Prepared + '_>> {
        let prior = self.prior()?;
        let what = &target.spec.id;
        let ObjectCondition {
            sdf_u,
            norm,
            cond,
            prompt,
        } = ObjectCondition::new(prior, target.spec, target.mesh)?;
        let uncond = prior
            .context(&[String::new()])
            .map_err(|e| Error::input(format!("{e:#}")))?;
        let sdf = SignedDistance::new(target.mesh, what)?.with_sign_grid(target.mesh, 32);
        Ok(Box::new(PreparedObject {
            prior,
            options: &self.options,
            sdf_u,
            norm,
            cond,
            uncond,
            prompt,
            sdf,
        }))
    }
}

/// What the prior needs of an object: its SDF grid in the prior's units, the
/// normalisation that put it there, and the text condition of its category.
pub struct ObjectCondition {
    /// The object's SDF `[1, 1, 64^3]` in the prior's units.
    pub sdf_u: Tensor,
    /// Object frame (m) to the prior's units.
    pub norm: Normalisation,
    /// The prompt's text embedding `[1, 1, D]`.
    pub cond: Tensor,
    /// The category's prompt (GHOP.md's template).
    pub prompt: String,
}

impl ObjectCondition {
    /// The object's condition; errors name the object (and its category).
    pub fn new(
        prior: &Prior,
        spec: &harness::objects::ObjectSpec,
        mesh: &harness::Mesh,
    ) -> Result<ObjectCondition> {
        let what = &spec.id;
        let (sdf_u, norm) = object_sdf_tensor(mesh, SDF_RES, &prior.device)
            .map_err(|e| Error::input(format!("object `{what}`: {e:#}")))?;
        let prompt = crate::text::prompt(&spec.category, false).map_err(Error::input)?;
        let cond = prior.context(std::slice::from_ref(&prompt)).map_err(|e| {
            Error::input(format!(
                "object `{what}` (category `{}`): {e:#}",
                spec.category
            ))
        })?;
        Ok(ObjectCondition {
            sdf_u,
            norm,
            cond,
            prompt,
        })
    }
}

struct PreparedObject<'a> {
    prior: &'a Prior,
    options: &'a SynthOptions,
    sdf_u: Tensor,
    norm: Normalisation,
    cond: Tensor,
    uncond: Tensor,
    prompt: String,
    sdf: SignedDistance,
}

/// Result of the SDS stage: object -> hand rotation and translation (metres) and the
/// articulation, with the SDS loss trace's first and last values.
pub struct SdsResult {
    pub rotation: [[f64; 3]; 3],
    pub translation: Vec3,
    pub articulation: Vec<f64>,
    pub loss_first: f64,
    pub loss_last: f64,
}

impl Prepared for PreparedObject<'_> {
    fn grasp(&self, index: usize, seed: u64, opts: &GenerateOptions) -> Result<GraspRecord> {
        self.grasps(&[(index, seed)], opts)
            .pop()
            .expect("one result per grasp")
    }

    fn batch(&self) -> usize {
        self.options.batch.max(1)
    }

    /// SDS and the ranking run the batch through the prior together; each grasp is then
    /// refined alone (a failed refinement fails only its grasp).
    fn grasps(&self, batch: &[(usize, u64)], opts: &GenerateOptions) -> Vec<Result<GraspRecord>> {
        if opts.side != Side::Right || opts.hand_model != "open" {
            let e = "the ghop generator makes right `open` hands (its prior was trained on them)";
            return batch.iter().map(|_| Err(Error::input(e))).collect();
        }
        let seeds: Vec<u64> = batch.iter().map(|&(_, s)| s).collect();
        let together = || -> anyhow::Result<(Vec<SdsResult>, Vec<f64>)> {
            let sds = sds(
                self.prior,
                &self.sdf_u,
                &self.norm,
                &self.cond,
                &self.uncond,
                self.options,
                &seeds,
            )?;
            let grids = sds
                .iter()
                .map(|s| grid_of(self.prior, &self.sdf_u, &self.norm, s))
                .collect::<anyhow::Result<Vec<_>>>()?;
            let cond = self.cond.repeat((seeds.len(), 1, 1))?;
            let scores = rank_scores(
                self.prior,
                &Tensor::cat(&grids, 0)?,
                &cond,
                &self.options.rank_steps,
                self.options.rank_draws,
                &seeds,
            )?;
            Ok((sds, scores))
        };
        let (sds, scores) = match together() {
            Ok(r) => r,
            Err(e) => {
                let e = format!("{e:#}");
                return batch.iter().map(|_| Err(Error::input(e.clone()))).collect();
            }
        };
        sds.iter()
            .zip(scores)
            .map(|(s, score)| {
                self.record(s, score)
                    .map_err(|e| Error::input(format!("{e:#}")))
            })
            .collect()
    }
}

impl PreparedObject<'_> {
    /// The record of one SDS result with its ranking score, refined on the mesh.
    fn record(&self, sds: &SdsResult, score: f64) -> anyhow::Result<GraspRecord> {
        let (spec, refine) =
            hand_in_object_frame(self.prior, sds, &self.sdf, self.options.refine_steps)?;
        Ok(GraspRecord {
            score: Some(score),
            meta: Some(serde_json::json!({
                "prompt": self.prompt,
                "sds_iterations": self.options.iterations,
                "sds_batch": self.batch(),
                "sds_loss_first": sds.loss_first,
                "sds_loss_last": sds.loss_last,
                "refine_steps": self.options.refine_steps,
                "refine_loss_first": refine.0,
                "refine_loss_last": refine.1,
                "score": "G-HOP ranking: mean 0.5 sum(((1 - abar)(eps_hat - eps))^2), lower is better",
            })),
            ..GraspRecord::generated(spec)
        })
    }
}

/// The rotation `[3, 3]` of a 6D parameter `[1, 6]`.
fn rotation_of(r6: &Tensor) -> candle_core::Result<[[f64; 3]; 3]> {
    let r = rotation_6d(r6)?.squeeze(0)?.to_vec2::<f32>()?;
    Ok(std::array::from_fn(|i| {
        std::array::from_fn(|j| f64::from(r[i][j]))
    }))
}

/// The values of a tensor, flattened, as f64.
fn values(t: &Tensor) -> candle_core::Result<Vec<f64>> {
    Ok(t.flatten_all()?
        .to_vec1::<f32>()?
        .into_iter()
        .map(f64::from)
        .collect())
}

fn tensor_f32(v: &[f64], shape: &[usize], dev: &Device) -> candle_core::Result<Tensor> {
    Tensor::from_vec(v.iter().map(|&x| x as f32).collect::<Vec<_>>(), shape, dev)
}

/// `[B, 4, 4]` object -> hand transforms from the 6D rotations `[B, 6]` and the object
/// centre's offsets from the hand frame's centre `[B, 3]` (n-units):
/// `t = c + 0.2 delta - R centre`.
fn object_to_hand(
    r6: &Tensor,
    delta: &Tensor,
    centre: Vec3,
    c: Vec3,
) -> candle_core::Result<Tensor> {
    let dev = r6.device();
    let b = r6.dim(0)?;
    let r = rotation_6d(r6)?; // [B, 3, 3]
    let centre_t = tensor_f32(&centre, &[1, 3, 1], dev)?;
    let c_t = tensor_f32(&c, &[1, 3, 1], dev)?;
    let t = (delta
        .reshape((b, 3, 1))?
        .affine(N_SCALE, 0.0)?
        .broadcast_add(&c_t)?
        - r.broadcast_matmul(&centre_t)?)?;
    let top = Tensor::cat(&[&r, &t], 2)?;
    let bottom = Tensor::new(&[[[0f32, 0.0, 0.0, 1.0]]], dev)?.repeat((b, 1, 1))?;
    Tensor::cat(&[&top, &bottom], 1)
}

/// One sample's SDS state: its generator (its own draws, in the order a lone run makes
/// them) and its loss trace's ends.
struct Sample {
    rng: SplitMix64,
    loss_first: f64,
    loss_last: f64,
}

/// Score distillation from seeded starts, one per seed (GHOP.md's initialisation and
/// loop), through the prior as one batch. The loss is the sum of the samples' own SDS
/// losses (each with its own respaced step, noise and weight), so each sample's
/// gradient is the one it would have alone; AdamW acts element by element.
pub fn sds(
    prior: &Prior,
    sdf_u: &Tensor,
    norm: &Normalisation,
    cond: &Tensor,
    uncond: &Tensor,
    o: &SynthOptions,
    seeds: &[u64],
) -> anyhow::Result<Vec<SdsResult>> {
    let dev = &prior.device;
    let b = seeds.len();
    let mut samples: Vec<Sample> = seeds
        .iter()
        .map(|&s| Sample {
            rng: SplitMix64::seeded(s),
            loss_first: f64::NAN,
            loss_last: f64::NAN,
        })
        .collect();
    let (mut r6s, mut ds) = (Vec::with_capacity(6 * b), Vec::with_capacity(3 * b));
    for s in &mut samples {
        r6s.extend(matrix_to_6d(&s.rng.rotation()));
        ds.extend((0..3).map(|_| s.rng.range(-0.25, 0.25)));
    }
    let r6 = Var::from_tensor(&tensor_f32(&r6s, &[b, 6], dev)?)?;
    let delta = Var::from_tensor(&tensor_f32(&ds, &[b, 3], dev)?)?;
    let theta = Var::from_tensor(&prior.hand.mean_pose().unsqueeze(0)?.repeat((b, 1))?)?;
    let mut opt = AdamW::new(
        vec![r6.clone(), delta.clone(), theta.clone()],
        ParamsAdamW {
            lr: o.lr,
            weight_decay: 0.01,
            ..Default::default()
        },
    )?;
    let c = frame_centre(&prior.hand);
    let first = prior.first_stage();
    let oc = prior.cfg.object_channels();
    let (cond, uncond) = (cond.repeat((b, 1, 1))?, uncond.repeat((b, 1, 1))?);
    let sched = &prior.respaced;
    for it in 0..o.iterations {
        let frac = it as f64 / o.iterations.max(1) as f64;
        opt.set_learning_rate(
            o.lr_end + 0.5 * (o.lr - o.lr_end) * (1.0 + (std::f64::consts::PI * frac).cos()),
        );
        let m = object_to_hand(r6.as_tensor(), delta.as_tensor(), norm.centre, c)?;
        let x = interaction::build(
            &prior.cfg,
            &first,
            &prior.hand,
            sdf_u,
            norm,
            &m,
            theta.as_tensor(),
        )?;
        let min_obj = x
            .narrow(1, 0, oc)?
            .flatten_from(1)?
            .min(1)?
            .to_vec1::<f32>()?;
        let xd = x.detach();
        let (mut steps, mut x_t) = (Vec::with_capacity(b), Vec::with_capacity(b));
        for (k, s) in samples.iter_mut().enumerate() {
            let hi = max_step(f64::from(min_obj[k])).max(o.min_step);
            let i = o.min_step + s.rng.below(hi - o.min_step + 1);
            let xk = xd.narrow(0, k, 1)?;
            let noise = seeded_noise(xk.dims(), s.rng.next_u64(), DType::F32, dev)?;
            x_t.push(sched.q_sample(&xk, i, &noise)?);
            steps.push(i);
        }
        let x_t = Tensor::cat(&x_t, 0)?;
        let t: Vec<u32> = steps.iter().map(|&i| sched.timesteps[i] as u32).collect();
        let t = Tensor::new(t.as_slice(), dev)?;
        let eps = prior.guided_eps(&x_t, &t, &cond, &uncond, o.guidance, &o.guided)?;
        let mut loss = Tensor::zeros((), DType::F32, dev)?;
        for (k, &i) in steps.iter().enumerate() {
            let x0 = sched
                .x0_from_eps(&x_t.narrow(0, k, 1)?, i, &eps.narrow(0, k, 1)?)?
                .clamp(-1.0, 1.0)?;
            let lk = sds_loss(&x.narrow(0, k, 1)?, &x0, sched.alphas_cumprod[i], oc)?;
            let l = f64::from(lk.to_scalar::<f32>()?);
            let s = &mut samples[k];
            if it == 0 {
                s.loss_first = l;
            }
            s.loss_last = l;
            loss = (loss + lk)?;
        }
        opt.backward_step(&loss)?;
    }
    let m = object_to_hand(r6.as_tensor(), delta.as_tensor(), norm.centre, c)?;
    let mut out = Vec::with_capacity(b);
    for (k, s) in samples.iter().enumerate() {
        let mk = m.get(k)?.to_vec2::<f32>()?;
        out.push(SdsResult {
            rotation: rotation_of(&r6.as_tensor().narrow(0, k, 1)?)?,
            translation: [0, 1, 2].map(|j| f64::from(mk[j][3])),
            articulation: values(&theta.as_tensor().get(k)?)?,
            loss_first: s.loss_first,
            loss_last: s.loss_last,
        });
    }
    Ok(out)
}

/// The interaction grid `[1, C, 16^3]` of an SDS result.
pub fn grid_of(
    prior: &Prior,
    sdf_u: &Tensor,
    norm: &Normalisation,
    s: &SdsResult,
) -> anyhow::Result<Tensor> {
    let dev = &prior.device;
    let mut m = [0f64; 16];
    for i in 0..3 {
        for j in 0..3 {
            m[4 * i + j] = s.rotation[i][j];
        }
        m[4 * i + 3] = s.translation[i];
    }
    m[15] = 1.0;
    let m = tensor_f32(&m, &[1, 4, 4], dev)?;
    let theta = tensor_f32(&s.articulation, &[1, 45], dev)?;
    Ok(interaction::build(
        &prior.cfg,
        &prior.first_stage(),
        &prior.hand,
        sdf_u,
        norm,
        &m,
        &theta,
    )?)
}

/// The hand of an SDS result in the object's frame, refined on the mesh for `steps`
/// Adam steps (lr 1e-3): `0.1 MSE(verts, verts_0) + missed contact + penetration`, all
/// in cm^2 — missed contact: per contact zone, the squared distance of its closest vertex
/// when that vertex is outside and within 5 cm; penetration: the squared depth of every
/// inside vertex. Distances come from the mesh's exact signed distance, linearised at
/// each step (value plus gradient direction) so that they differentiate.
/// Returns the record's hand and the refinement loss before/after.
pub fn hand_in_object_frame(
    prior: &Prior,
    s: &SdsResult,
    sdf: &SignedDistance,
    steps: usize,
) -> anyhow::Result<(HandSpec, (f64, f64))> {
    let dev = &prior.device;
    // Object frame: v_o = R^T (v_h - t) = Rh v_h + th.
    let rt: [[f64; 3]; 3] = std::array::from_fn(|i| std::array::from_fn(|j| s.rotation[j][i]));
    let sds_pose = Pose {
        rotation: s.rotation,
        translation: s.translation,
    };
    let th = harness::mesh::scale(sds_pose.rotate_inverse(s.translation), -1.0);
    let r6 = Var::from_tensor(&tensor_f32(&matrix_to_6d(&rt), &[1, 6], dev)?)?;
    let tv = Var::from_tensor(&tensor_f32(&th, &[1, 3], dev)?)?;
    let theta = Var::from_tensor(&tensor_f32(&s.articulation, &[1, 45], dev)?)?;
    let zones = &harness::hand::open::hand(Side::Right).contact_zones;
    let posed = |r6: &Tensor, t: &Tensor, theta: &Tensor| -> candle_core::Result<Tensor> {
        let v = prior.hand.forward(theta)?.vertices; // [1, V, 3]
        let r = rotation_6d(r6)?;
        v.matmul(&r.transpose(1, 2)?)?
            .broadcast_add(&t.unsqueeze(1)?)
    };
    let v0 = posed(r6.as_tensor(), tv.as_tensor(), theta.as_tensor())?.detach();
    let mut opt = AdamW::new(
        vec![r6.clone(), tv.clone(), theta.clone()],
        ParamsAdamW {
            lr: 1e-3,
            weight_decay: 0.0,
            ..Default::default()
        },
    )?;
    let (mut first, mut last) = (f64::NAN, f64::NAN);
    for step in 0..steps {
        let v = posed(r6.as_tensor(), tv.as_tensor(), theta.as_tensor())?;
        let vs = v.squeeze(0)?.to_vec2::<f32>()?;
        // Per vertex: signed distance (m) and its gradient direction.
        let mut d = vec![0f64; vs.len()];
        let mut g = vec![[0f64; 3]; vs.len()];
        for (k, p) in vs.iter().enumerate() {
            let p = [p[0], p[1], p[2]].map(f64::from);
            if let Some((dist, c)) = sdf.closest_within(p, 0.05) {
                let dir = [p[0] - c[0], p[1] - c[1], p[2] - c[2]];
                let n = (dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2])
                    .sqrt()
                    .max(1e-12);
                let sgn = if dist < 0.0 { -1.0 } else { 1.0 };
                d[k] = dist;
                g[k] = dir.map(|x| sgn * x / n);
            } else {
                d[k] = f64::INFINITY;
            }
        }
        // Loss terms as weights on linearised distances: sum_k a_k (d_k + g_k.(v - v*))^2.
        let mut weight = vec![0f32; vs.len()];
        for (k, &dk) in d.iter().enumerate() {
            if dk < 0.0 {
                weight[k] = 1.0;
            }
        }
        for zone in 0..6u8 {
            let best = (0..vs.len())
                .filter(|&k| zones[k] == zone)
                .min_by(|&a, &b| d[a].total_cmp(&d[b]));
            if let Some(k) = best.filter(|&k| d[k] > 0.0 && d[k] < 0.05) {
                weight[k] += 1.0;
            }
        }
        let finite = |x: f64| if x.is_finite() { x } else { 0.0 };
        let dt = tensor_f32(
            &d.iter().map(|&x| finite(x) * 100.0).collect::<Vec<_>>(),
            &[1, vs.len()],
            dev,
        )?;
        let gt = tensor_f32(
            &g.iter().flatten().copied().collect::<Vec<_>>(),
            &[1, vs.len(), 3],
            dev,
        )?;
        let wt = Tensor::from_vec(weight, (1, vs.len()), dev)?;
        let lin = (dt + ((&v - v.detach())? * gt)?.sum(2)?.affine(100.0, 0.0)?)?;
        let contact = (lin.sqr()? * wt)?.sum_all()?;
        let damp = ((&v - &v0)?.affine(100.0, 0.0)?.sqr()?.mean_all()? * 0.1)?;
        let loss = (contact + damp)?;
        let l = f64::from(loss.to_scalar::<f32>()?);
        if step == 0 {
            first = l;
        }
        last = l;
        opt.backward_step(&loss)?;
    }
    let r = rotation_of(r6.as_tensor())?;
    let t = values(tv.as_tensor())?;
    // MANO's global rotation turns about the wrist joint J0: v = R (v_h - J0) + J0 + transl
    // must equal R v_h + t, so transl = t + R J0 - J0.
    let j0 = prior.hand.rest_joint(0);
    let rj = Pose {
        rotation: r,
        translation: [0.0; 3],
    }
    .rotate(j0);
    let transl = [0, 1, 2].map(|k| t[k] + rj[k] - j0[k]);
    let articulation = values(theta.as_tensor())?;
    let spec = HandSpec {
        model: "open".into(),
        side: Some("right".into()),
        global_orient: Some(Pose::axis_angle_from_rotation(&r).to_vec()),
        hand_pose: Some(articulation),
        transl: Some(transl.to_vec()),
        flat_hand_mean: Some(true),
        ..HandSpec::default()
    };
    Ok((spec, (first, last)))
}

/// Registers `ghop` with the shipped prior and GHOP.md's settings.
pub fn register(registry: &mut harness::generate::Registry) {
    registry.register(Box::new(Ghop::new(None, SynthOptions::default())));
}
