//! How many solver iterations does rapier need to give the held / dropped outcome of the
//! legacy code's 150? Drops random finger-tip grasps of three objects with several
//! iteration counts and prints how often each agrees with 150 on "held" (moved < 2 cm)
//! (run with
//! `cargo test -p sim --release --test it solver_iterations -- --ignored --nocapture`).

use crate::common;
use common::*;
use sim::{drop_test, DropParams, ObjectBody, StaticHand};

/// xorshift64*: a fixed, dependency-free stream of uniform numbers.
struct Rng(u64);

impl Rng {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    }

    fn below(&mut self, n: usize) -> usize {
        ((self.uniform() * n as f64) as usize).min(n - 1)
    }
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// 2-5 finger tips (1 cm icospheres) on random surface points, sunk -2..6 mm.
fn random_hand(mesh: &Mesh, rng: &mut Rng) -> StaticHand {
    let fingers: Vec<Mesh> = (0..2 + rng.below(4))
        .map(|_| {
            let [a, b, c] = mesh.1[rng.below(mesh.1.len())].map(|i| mesh.0[i as usize]);
            let (e1, e2) = (sub(b, a), sub(c, a));
            let n = [
                e1[1] * e2[2] - e1[2] * e2[1],
                e1[2] * e2[0] - e1[0] * e2[2],
                e1[0] * e2[1] - e1[1] * e2[0],
            ];
            let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            let (mut u, mut v) = (rng.uniform(), rng.uniform());
            if u + v > 1.0 {
                (u, v) = (1.0 - u, 1.0 - v);
            }
            let lift = 0.01 - (-0.002 + 0.008 * rng.uniform());
            let centre = [0, 1, 2].map(|k| a[k] + u * e1[k] + v * e2[k] + lift * n[k] / len);
            icosphere(centre, 0.01, 2)
        })
        .collect();
    let (v, f) = merge(&fingers);
    StaticHand::new(&v, &f).unwrap()
}

#[test]
#[ignore = "prints an experiment"]
fn agreement_with_150_iterations() {
    let meshes = [
        cuboid([0.0; 3], [0.02, 0.03, 0.04]),
        icosphere([0.0; 3], 0.035, 3),
        torus(0.04, 0.015, 48, 12),
    ];
    let objects: Vec<ObjectBody> = meshes.iter().map(object).collect();
    let counts = [150, 300, 50, 30, 10];
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    for (mode, params) in [
        ("legacy", DropParams::legacy as fn([f64; 3]) -> DropParams),
        ("strict", DropParams::strict),
    ] {
        let mut moved = vec![Vec::new(); counts.len()];
        let mut seconds = vec![0.0; counts.len()];
        for _ in 0..90 {
            let k = rng.below(meshes.len());
            let hand = random_hand(&meshes[k], &mut rng);
            let mut gravity = [0.0; 3];
            gravity[rng.below(3)] = if rng.uniform() < 0.5 { 9.8 } else { -9.8 };
            for (i, &n) in counts.iter().enumerate() {
                let p = DropParams {
                    solver_iterations: n,
                    ..params(gravity)
                };
                let t = std::time::Instant::now();
                let r = drop_test(&hand, &objects[k], IDENTITY, [0.0; 3], &p).unwrap();
                seconds[i] += t.elapsed().as_secs_f64();
                moved[i].push(r.translation_m);
            }
        }
        let held = |m: &[f64]| m.iter().map(|&d| d < 0.02).collect::<Vec<_>>();
        let reference = held(&moved[0]);
        println!(
            "{mode}: {} of {} grasps held at 150 iterations",
            reference.iter().filter(|h| **h).count(),
            reference.len()
        );
        for (i, n) in counts.iter().enumerate() {
            let agree = held(&moved[i])
                .iter()
                .zip(&reference)
                .filter(|(a, b)| a == b)
                .count();
            let mean_diff = moved[i]
                .iter()
                .zip(&moved[0])
                .map(|(a, b)| (a - b).abs())
                .sum::<f64>()
                / moved[i].len() as f64;
            println!(
                "  {n:>3} iterations: held/dropped agrees {agree}/{}, mean |diff| {:.3} cm, {:.1} ms per drop",
                reference.len(),
                mean_diff * 100.0,
                seconds[i] * 1e3 / moved[i].len() as f64
            );
        }
    }
}
