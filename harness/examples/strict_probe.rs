//! A look inside `strict`'s articulated hand: scores the demo's grasps (or a grasp file's)
//! with the squeeze test under a few parameter variants and prints, per grasp, how far
//! the squeeze moved the object and which directions held, with the time.
//! `cargo run --release -p harness --example strict_probe [grasps.jsonl objects]`

use std::time::Instant;

use harness::articulation::{articulate, ArticulationParams};
use harness::evaluate::{gap_to, near_to, EvalOptions};
use harness::hand::{hand_model, HandContext};
use harness::objects::ObjectSet;
use harness::prepared::PreparedObject;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let dir = std::env::temp_dir().join(format!("strict-probe-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (objects, grasps) = match args.get(1) {
        Some(g) => (
            ObjectSet::open(&args[2]).unwrap(),
            std::path::PathBuf::from(g),
        ),
        None => {
            let set = ObjectSet::primitives();
            let g = harness::demo::write_demo_grasps(&set, &dir).unwrap();
            (set, g)
        }
    };
    let strict = harness::protocol::by_name("strict").unwrap();
    let decomposition = EvalOptions::default().decomposition_for(strict);
    let cache = sim::DecompositionCache::from_env();
    let ctx = HandContext::new(grasps.parent().unwrap().into(), None);
    let variants = variants();
    let forces: Vec<[f64; 3]> = harness::evaluate::Axis::ALL
        .iter()
        .map(|a| a.vector(1.0))
        .collect();
    for line in std::fs::read_to_string(&grasps).unwrap().lines() {
        let rec = harness::grasp::parse_line(line).unwrap();
        let spec = objects.get(&rec.object).unwrap();
        let object = PreparedObject::new(spec).unwrap();
        let body = object.body(&cache, &decomposition).unwrap();
        let pose = rec.pose().unwrap();
        let hand = hand_model(&rec.hand.model)
            .unwrap()
            .build(&rec.hand, &ctx)
            .unwrap();
        let depth = {
            let warn = |_: String| {};
            let opts = EvalOptions {
                simulate: false,
                ..EvalOptions::default()
            };
            let ev = harness::evaluate::Evaluator::new(
                &objects,
                strict,
                opts,
                sim::DecompositionCache::disabled(),
                &warn,
            );
            ev.evaluate_hand(&rec.object, &pose, &hand)
                .unwrap()
                .max_depth_cm
        };
        if depth > 100.0 * harness::evaluate::STRICT_GATE_M {
            println!("{:26} gated  depth {depth:.2} cm", rec.id);
            continue;
        }
        for (name, params, art_params) in &variants {
            let t = Instant::now();
            let gap = |p: &[[f64; 3]], cap: f64| gap_to(&object, &pose, p, cap);
            let near = |p: [f64; 3], band: f64| near_to(&object, &pose, p, band);
            let mut art_params = *art_params;
            if let Some((factor, _)) = art_params.balanced_force {
                // `bf` is a multiple of the object's weight under the squeeze's mass model.
                let weight = body.mass_kg(&params.mass) * params.gravity;
                // A negative `bf` is a fraction of the push that takes a joint to its cap.
                let total = if factor < 0.0 {
                    factor
                } else {
                    factor * weight
                };
                art_params.balanced_force = Some((total, params.joint_stiffness));
            }
            let art = articulate(&hand, &gap, &near, &art_params).unwrap();

            let built = sim::ArticulatedHand::new(&art.links).unwrap();
            let r = sim::squeeze_test(
                &built,
                &body,
                pose.rotation,
                pose.translation,
                params,
                &forces,
            );
            let ms = t.elapsed().as_secs_f64() * 1e3;
            match r {
                Ok(r) => {
                    let held: String = r
                        .directions
                        .iter()
                        .map(|d| {
                            if d.translation_m < 0.02 && d.rotation_rad.to_degrees() < 15.0 {
                                'H'
                            } else {
                                '.'
                            }
                        })
                        .collect();
                    let held2: String = r
                        .from_settled
                        .iter()
                        .map(|d| {
                            if d.translation_m < 0.02 && d.rotation_rad.to_degrees() < 15.0 {
                                'H'
                            } else {
                                '.'
                            }
                        })
                        .collect();
                    let max_t = r
                        .directions
                        .iter()
                        .map(|d| d.translation_m * 100.0)
                        .fold(0.0, f64::max);
                    let max_r = r
                        .directions
                        .iter()
                        .map(|d| d.rotation_rad.to_degrees())
                        .fold(0.0, f64::max);
                    let o = r.settle.final_offset.map(|c| (c * 1000.0).round() / 10.0);
                    let balance = art
                        .balance_residual
                        .map_or(String::new(), |r| format!(" balance residual {r:.2}"));
                    println!(
                        "{:26} {:10} opened {:?} settle {:4.1} cm {:?} {:4.0} deg  {held} {held2} max {max_t:.1} cm {max_r:.0} deg  {ms:.0} ms{balance}",
                        rec.id,
                        name,
                        art.opened.map(|t| (t * 10.0).round() as u8),
                        r.settle.translation_m * 100.0,
                        o,
                        r.settle.rotation_rad.to_degrees(),
                    );
                }
                Err(e) => println!("{:26} {name:10} error {e}", rec.id),
            }
        }
    }
}

/// The parameter sets to compare (name, parameters, hand parameters), from
/// `PROBE="k=1,ts=0.5;sq=1"`.
fn variants() -> Vec<(String, sim::SqueezeParams, ArticulationParams)> {
    let base = sim::SqueezeParams::strict();
    let strict = ArticulationParams::strict();
    let mut out = vec![("strict".to_string(), base.clone(), strict)];
    for spec in std::env::var("PROBE")
        .unwrap_or_default()
        .split(';')
        .filter(|s| !s.is_empty())
    {
        // `k=1,ts=0.5,mu=1,pen=0.002`
        let (mut p, mut a) = (base.clone(), strict);
        for kv in spec.split(',') {
            let (k, v) = kv.split_once('=').unwrap();
            let v: f64 = v.parse().unwrap();
            match k {
                "k" => p.joint_stiffness = v,
                "d" => p.joint_damping = v,
                "ts" => a.torque_scale = v,
                "clear" => a.clearance_m = v,
                "sq" => a.squeeze_fraction = v,
                "bf" => a.balanced_force = Some((v, 0.0)),
                "bmu" => a.balance_friction = v,
                "hinge" => a.hinges = v > 0.0,
                "ramp" => p.ramp_s = v,
                "mu" => p.friction = v,
                "pen" => p.allowed_penetration_m = v,
                "sub" => p.substeps = v as u32,
                "it" => p.solver_iterations = v as u32,
                "dt" => p.dt = v,
                "cv" => p.max_corrective_velocity_m_s = v,
                "rest" => p.rest_s = v,
                "hz" => p.contact_hz = v,
                "zeta" => p.contact_damping = v,
                "rho" => p.mass = sim::Mass::Density { kg_per_m3: v },
                _ => panic!("unknown {k}"),
            }
        }
        out.push((spec.to_string(), p, a));
    }
    out
}
