//! `random`: the lower-bound row. A uniformly random global orientation, each joint
//! flexed by a uniform angle in its range, and the palm centre put 0-3 cm off a random
//! surface point in a random direction of the outer half-space. No search, no check.

use harness::error::{Error, Result};
use harness::generate::{GenerateOptions, GraspGenerator, Prepared, Target};
use harness::grasp::GraspRecord;
use harness::hand::kinematics::Mat3;
use harness::mesh::{add, dot, scale, Vec3};
use harness::pose::Pose;

use crate::heuristic::{frame, record, HandConfig, SurfaceSamples};

/// Farthest the palm centre is put from the surface point (m).
pub const MAX_OFFSET: f64 = 0.03;

/// A small deterministic generator (SplitMix64): the same seed gives the same grasps on
/// every machine and thread count.
#[derive(Clone, Debug)]
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Rng {
        Rng(seed ^ 0x9e37_79b9_7f4a_7c15)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// Uniform in 0..n.
    pub fn below(&mut self, n: usize) -> usize {
        ((self.uniform() * n as f64) as usize).min(n.saturating_sub(1))
    }

    pub fn normal(&mut self) -> f64 {
        let u = self.uniform().max(1e-300);
        let v = self.uniform();
        (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
    }

    /// Uniform on the unit sphere.
    pub fn unit_vector(&mut self) -> Vec3 {
        loop {
            let v = [self.normal(), self.normal(), self.normal()];
            let n = dot(v, v).sqrt();
            if n > 1e-9 {
                return scale(v, 1.0 / n);
            }
        }
    }

    /// A uniformly random rotation (a normalised Gaussian quaternion).
    pub fn rotation(&mut self) -> Mat3 {
        loop {
            let q = [self.normal(), self.normal(), self.normal(), self.normal()];
            if let Some(r) = Pose::rotation_from_quat_wxyz(q) {
                return r;
            }
        }
    }
}

/// The `random` generator.
pub struct RandomGrasps;

impl GraspGenerator for RandomGrasps {
    fn name(&self) -> &'static str {
        "random"
    }

    fn summary(&self) -> &'static str {
        "lower bound: random orientation and articulation, palm 0-3 cm off a random surface point"
    }

    fn needs(&self) -> &'static str {
        "nothing"
    }

    fn prepare(&self, target: &Target) -> Result<Box<dyn Prepared + '_>> {
        target.mesh.validate(&target.spec.id)?;
        if target.mesh.faces.is_empty() {
            return Err(Error::mesh(&target.spec.id, "has no faces"));
        }
        Ok(Box::new(RandomPrepared {
            samples: SurfaceSamples::new(target.mesh, 1024, 0x5eed),
        }))
    }
}

struct RandomPrepared {
    samples: SurfaceSamples,
}

impl Prepared for RandomPrepared {
    fn grasp(&self, _index: usize, seed: u64, opts: &GenerateOptions) -> Result<GraspRecord> {
        let hand = frame(opts.side);
        let mut rng = Rng::new(seed);
        let rotation = rng.rotation();
        let mut flex = [0.0; 15];
        for (j, f) in flex.iter_mut().enumerate() {
            *f = rng.range(hand.min_flex[j], hand.max_flex[j]);
        }
        let (point, normal) = self.samples.pick(&mut rng);
        let mut u = rng.unit_vector();
        if dot(u, normal) < 0.0 {
            u = scale(u, -1.0);
        }
        let centre = add(point, scale(u, rng.range(0.0, MAX_OFFSET)));
        let config = HandConfig::with_palm_at(hand, rotation, centre, flex);
        record(
            hand,
            &config,
            opts,
            serde_json::json!({ "surface_point": point, "palm_centre": centre }),
        )
    }
}
