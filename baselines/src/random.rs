//! `random`: the lower-bound row. A uniformly random global orientation, each joint
//! flexed by a uniform angle in its range, and the palm centre put 0-3 cm off a random
//! surface point in a random direction of the outer half-space. No search, no check.

use harness::error::{Error, Result};
use harness::generate::{GenerateOptions, GraspGenerator, Prepared, Target};
use harness::grasp::GraspRecord;
use harness::mesh::{add, dot, scale};
use harness::rng::SplitMix64;

use crate::hand_frame::{frame, record, HandConfig, SurfaceSamples};

/// Farthest the palm centre is put from the surface point (m).
pub const MAX_OFFSET: f64 = 0.03;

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
        let mut rng = SplitMix64::seeded(seed);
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
