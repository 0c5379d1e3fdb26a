//! The native baselines (`heuristic`, `random`): determinism, contact and penetration
//! measured with the harness's own geometry on the posed record, refinement, and that
//! `random` is worse than `heuristic`.

use std::time::Instant;

use baselines::hand_frame::frame;
use baselines::heuristic::{Heuristic, Planner};
use baselines::random::RandomGrasps;
use harness::generate::{grasp_seed, GenerateOptions, GraspGenerator, Target};
use harness::geometry::{Inside, SurfaceMesh, WindingMesh};
use harness::grasp::GraspRecord;
use harness::hand::open;
use harness::mesh::{add, scale, Mesh};
use harness::objects::{Builtin, ObjectSet, ObjectSpec};
use harness::Side;

fn spec_of(b: Builtin) -> ObjectSpec {
    ObjectSet::primitives()
        .get(&format!("primitives/{}", b.name()))
        .unwrap()
        .clone()
}

/// `n` grasps of `g` on one object, as `generate_file` makes them (without the file).
fn grasps(g: &dyn GraspGenerator, b: Builtin, n: usize, seed: u64) -> Vec<GraspRecord> {
    let spec = spec_of(b);
    let mesh = spec.load().unwrap();
    let prepared = g
        .prepare(&Target {
            spec: &spec,
            mesh: &mesh,
        })
        .unwrap();
    let opts = GenerateOptions::default();
    (0..n)
        .map(|k| {
            prepared
                .grasp(k, grasp_seed(seed, &spec.id, k), &opts)
                .unwrap()
        })
        .collect()
}

/// (min signed distance, max depth) of the record's posed open hand, by the harness's
/// surface distance and winding-number inside test.
fn contact_and_depth(rec: &GraspRecord, mesh: &Mesh) -> (f64, f64) {
    let surface = SurfaceMesh::new(mesh, "object").unwrap();
    let winding = WindingMesh::new(mesh);
    let hand = open::hand(Side::Right).build(&rec.hand).unwrap();
    let mut min_sd = f64::INFINITY;
    let mut max_depth: f64 = 0.0;
    for &v in &hand.vertices {
        let d = surface.distance(v);
        let sd = if winding.contains(v) { -d } else { d };
        min_sd = min_sd.min(sd);
        max_depth = max_depth.max(-sd);
    }
    (min_sd, max_depth)
}

#[test]
fn same_seed_same_grasps_other_seed_other_grasps() {
    for g in [&Heuristic as &dyn GraspGenerator, &RandomGrasps] {
        let a = grasps(g, Builtin::Sphere, 2, 7);
        let b = grasps(g, Builtin::Sphere, 2, 7);
        let c = grasps(g, Builtin::Sphere, 2, 8);
        let json = |r: &[GraspRecord]| serde_json::to_string(r).unwrap();
        assert_eq!(json(&a), json(&b), "{}", g.name());
        assert_ne!(json(&a), json(&c), "{}", g.name());
        assert_ne!(
            serde_json::to_string(&a[0].hand).unwrap(),
            serde_json::to_string(&a[1].hand).unwrap()
        );
    }
}

#[test]
fn heuristic_grasps_touch_and_barely_penetrate_primitives() {
    for b in [Builtin::Sphere, Builtin::Box, Builtin::Cylinder] {
        let mesh = b.mesh();
        for rec in grasps(&Heuristic, b, 2, 0) {
            let (min_sd, depth) = contact_and_depth(&rec, &mesh);
            assert!(min_sd < 0.005, "{}: min signed distance {min_sd}", b.name());
            assert!(depth < 0.01, "{}: max depth {depth}", b.name());
            let h = &rec.hand;
            assert_eq!(h.model, "open");
            assert_eq!(h.hand_pose.as_ref().unwrap().len(), 45);
            assert_eq!(h.flat_hand_mean, Some(true));
        }
    }
}

#[test]
fn refinement_reduces_penetration_from_a_deep_start() {
    let mesh = Builtin::Sphere.mesh();
    let planner = Planner::new(&mesh, "sphere").unwrap();
    let hand = frame(Side::Right);
    let plan = planner.plan(hand, 3);
    // Push the planned hand 1.5 cm further in along the approach normal.
    let mut deep = plan.config.clone();
    deep.transl = add(deep.transl, scale(plan.approach_normal, -0.015));
    let before = planner.objective(hand, &deep);
    assert!(before.max_depth > 0.01, "{before:?}");
    let after = planner.objective(hand, &planner.refine(hand, &deep, 40));
    assert!(
        after.penetration < 0.5 * before.penetration && after.total() < before.total(),
        "before {before:?}, after {after:?}"
    );
    assert!(after.max_depth < before.max_depth);
}

#[test]
fn random_grasps_touch_less_often_than_heuristic_ones() {
    let mesh = Builtin::Box.mesh();
    let n = 6;
    let ratio = |g: &dyn GraspGenerator| {
        grasps(g, Builtin::Box, n, 1)
            .iter()
            .filter(|r| {
                let (min_sd, depth) = contact_and_depth(r, &mesh);
                min_sd < 0.005 && depth < 0.005
            })
            .count() as f64
            / n as f64
    };
    let (h, r) = (ratio(&Heuristic), ratio(&RandomGrasps));
    assert!(h > r, "heuristic {h} vs random {r}");
    assert_eq!(h, 1.0);
}

/// The planner's own posing (and its axis-angle output) is the harness's: the
/// record's hand built by the harness has the vertices the planner planned with.
#[test]
fn planner_posing_matches_the_harness() {
    use baselines::hand_frame::HandConfig;
    use harness::rng::SplitMix64;
    for side in [Side::Right, Side::Left] {
        let hand = frame(side);
        let mut rng = SplitMix64::seeded(5);
        for _ in 0..4 {
            let mut flex = [0.0; 15];
            for (j, f) in flex.iter_mut().enumerate() {
                *f = rng.range(hand.min_flex[j], hand.max_flex[j]);
            }
            let mut cfg = HandConfig::with_palm_at(hand, rng.rotation(), [0.01, 0.02, -0.03], flex);
            cfg.thumb_twist = rng.range(0.0, 0.7);
            let built = open::hand(side).build(&hand.spec(&cfg, "open")).unwrap();
            let posed = hand.posed(&cfg);
            for (i, v) in built.vertices.iter().enumerate() {
                let w = hand.vertex(&posed, i);
                let err = (0..3).map(|c| (v[c] - w[c]).abs()).fold(0.0, f64::max);
                assert!(err < 1e-9, "{side:?} vertex {i}: {err}");
            }
        }
    }
}

/// No grasp the planner makes has the object reaching into the hand as far as `strict`'s
/// gate (1 cm): on the primitives' mug, whose 4 mm walls pass between a finger's vertices
/// (3 of these 16 were gated before the planner measured it), the deepest point of the
/// object inside the closed hand by the harness's 1 mm lattice, which is not the
/// planner's own measure (its surface samples), stays under 1 cm.
#[test]
fn planner_keeps_thin_walls_out_of_the_hand() {
    use harness::geometry::{SurfaceMesh, WindingMesh};
    use harness::metrics::volume::{deepest_in_hand, Solid};
    let mesh = spec_of(Builtin::Mug).load().unwrap();
    let identity = |q: harness::mesh::Vec3| q;
    let os = SurfaceMesh::new(&mesh, "mug").unwrap();
    let ow = WindingMesh::new(&mesh);
    let object = Solid {
        surface: &os,
        winding: &ow,
        watertight: mesh.is_watertight(),
        to_local: &identity,
    };
    for rec in grasps(&Heuristic, Builtin::Mug, 16, 0) {
        let hand = open::hand(Side::Right).build(&rec.hand).unwrap().closed();
        let (hs, hw) = (
            SurfaceMesh::new(&hand, "hand").unwrap(),
            WindingMesh::new(&hand),
        );
        let solid = Solid {
            surface: &hs,
            winding: &hw,
            watertight: hand.is_watertight(),
            to_local: &identity,
        };
        let depth = match hand.aabb().intersection(&mesh.aabb()) {
            Some(region) => deepest_in_hand(&solid, &object, &region, 0.001),
            None => 0.0,
        };
        assert!(
            depth < 0.01,
            "{}: the mug reaches {depth} m into the hand",
            rec.id
        );
    }
}

/// The imbalance the planner closes the thumb by (the thumb's contacts recomputed per
/// twist, the rest's once) is the whole hand's, recomputed from scratch.
#[test]
fn the_thumbs_imbalance_is_the_whole_hands() {
    use baselines::heuristic::Planner;
    use harness::rng::SplitMix64;
    for b in Builtin::ALL {
        let mesh = spec_of(b).load().unwrap();
        let planner = Planner::new(&mesh, b.name()).unwrap();
        let hand = frame(Side::Right);
        let mut rng = SplitMix64::seeded(7);
        for _ in 0..3 {
            let (point, normal) = planner.approach(&mut rng);
            let fingers = harness::mesh::cross(normal, [0.0, 0.0, 1.0]);
            let fingers = if harness::mesh::norm(fingers) < 0.1 {
                [1.0, 0.0, 0.0]
            } else {
                harness::mesh::scale(fingers, 1.0 / harness::mesh::norm(fingers))
            };
            let mut cfg = planner.place_palm(hand, point, normal, fingers);
            let fast = planner.close_fingers(hand, &mut cfg);
            assert_eq!(fast, planner.imbalance(hand, &cfg), "{}", b.name());
        }
    }
}

/// The thumb base's twist is opposition on either side: it brings the flexed thumb's end
/// joint nearer the index finger's (flexed too) and the palm's centre.
#[test]
fn thumb_twist_opposes_the_fingers() {
    use baselines::hand_frame::{HandConfig, THUMB_BASE};
    use harness::mesh::{add, norm, sub};
    for side in [Side::Right, Side::Left] {
        let hand = frame(side);
        let mut flex = [0.0; 15];
        flex[..3].copy_from_slice(&[0.6, 0.6, 0.3]);
        flex[THUMB_BASE - 1] = 0.6;
        let tip = |twist: f64| {
            let identity = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
            let mut cfg = HandConfig::with_palm_at(hand, identity, [0.0; 3], flex);
            cfg.thumb_twist = twist;
            let posed = hand.posed(&cfg);
            // Joint positions; the palm centre is at the origin.
            let at = |j: usize| add(posed.global[j].t, cfg.transl);
            (norm(sub(at(15), at(3))), norm(at(15)))
        };
        let (index0, palm0) = tip(0.0);
        let (index1, palm1) = tip(0.6);
        assert!(index1 < index0 - 0.005, "{side:?}: {index1} vs {index0}");
        assert!(palm1 < palm0, "{side:?}: {palm1} vs {palm0}");
    }
}

/// `generate_file` writes the same bytes whatever the thread count, and `mano`
/// records carry the same pose.
#[test]
fn generated_files_do_not_depend_on_threads() {
    use harness::generate::generate_file;
    use harness::pipeline::Quiet;
    let dir = tempfile::tempdir().unwrap();
    let objects = ObjectSet::from_meshes("two", vec![("box".into(), Builtin::Box.mesh())]).unwrap();
    let mut files = Vec::new();
    for threads in [1, 2] {
        let out = dir.path().join(format!("{threads}.jsonl"));
        let opts = GenerateOptions {
            n: 3,
            threads,
            ..GenerateOptions::default()
        };
        let rep = generate_file(&Heuristic, &objects, &opts, &out, &Quiet).unwrap();
        assert_eq!(rep.written, 3);
        files.push(std::fs::read_to_string(out).unwrap());
    }
    assert_eq!(files[0], files[1]);
    let mano = grasps_with(&Heuristic, Builtin::Box, "mano");
    let open = grasps_with(&Heuristic, Builtin::Box, "open");
    assert_eq!(mano.hand.model, "mano");
    assert_eq!(mano.hand.hand_pose, open.hand.hand_pose);
}

fn grasps_with(g: &dyn GraspGenerator, b: Builtin, model: &str) -> GraspRecord {
    let spec = spec_of(b);
    let mesh = spec.load().unwrap();
    let prepared = g
        .prepare(&Target {
            spec: &spec,
            mesh: &mesh,
        })
        .unwrap();
    let opts = GenerateOptions {
        hand_model: model.into(),
        ..GenerateOptions::default()
    };
    prepared.grasp(0, 11, &opts).unwrap()
}

/// Quality and speed on the built-in primitives (run in release with `--ignored
/// --nocapture`).
#[test]
#[ignore]
fn measure_heuristic_on_primitives() {
    for b in Builtin::ALL {
        let mesh = b.mesh();
        let t = Instant::now();
        let recs = grasps(&Heuristic, b, 8, 0);
        let dt = t.elapsed().as_secs_f64();
        let stats: Vec<(f64, f64)> = recs.iter().map(|r| contact_and_depth(r, &mesh)).collect();
        let contact = stats.iter().filter(|s| s.0 < 0.005).count();
        let depth = stats.iter().map(|s| s.1).sum::<f64>() / stats.len() as f64;
        println!(
            "{:9} {} grasps {:.3} s/grasp contact {contact}/8 mean max depth {:.2} mm",
            b.name(),
            recs.len(),
            dt / recs.len() as f64,
            depth * 1000.0
        );
    }
}

/// The protocols' figures for `heuristic` and `random` on the built-in primitives (run in
/// release with `--ignored --nocapture`).
#[test]
#[ignore]
fn measure_protocols_on_primitives() {
    use harness::evaluate::EvalOptions;
    use harness::generate::generate_file;
    use harness::pipeline::{run, Quiet, RunOptions};
    let dir = tempfile::tempdir().unwrap();
    let objects =
        ObjectSet::open(&std::env::var("OBJECTS").unwrap_or_else(|_| "builtin:primitives".into()))
            .unwrap();
    let methods = std::env::var("METHODS").unwrap_or_else(|_| "heuristic,random".into());
    let n: usize = std::env::var("N")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(8);
    for g in [&Heuristic as &dyn GraspGenerator, &RandomGrasps] {
        if !methods.split(',').any(|m| m == g.name()) {
            continue;
        }
        let out = dir.path().join(format!("{}.jsonl", g.name()));
        let opts = GenerateOptions {
            n,
            threads: 1,
            ..GenerateOptions::default()
        };
        let t = Instant::now();
        let rep = generate_file(g, &objects, &opts, &out, &Quiet).unwrap();
        let dt = t.elapsed().as_secs_f64();
        println!(
            "{}: {} grasps in {dt:.2} s ({:.1} grasps/s, 1 thread), {} failures",
            g.name(),
            rep.written,
            rep.written as f64 / dt,
            rep.failures.len()
        );
        for protocol in ["grasptta", "strict"] {
            let p = harness::protocol::by_name(protocol).unwrap();
            let res = run(
                &objects,
                &out,
                &std::env::var("KEEP")
                    .map(std::path::PathBuf::from)
                    .unwrap_or_else(|_| dir.path().to_path_buf())
                    .join(format!("{}-{protocol}", g.name())),
                p,
                EvalOptions::default(),
                &RunOptions {
                    threads: 2,
                    shard: None,
                },
                &Quiet,
            )
            .unwrap();
            for (m, s) in &res.summary.methods {
                let figs: Vec<String> = s
                    .figures
                    .iter()
                    .map(|(k, v)| format!("{k}={:.3}", v.mean.unwrap_or(f64::NAN)))
                    .collect();
                println!("  {protocol} {m}: n={} {}", s.n_grasps, figs.join(" "));
            }
        }
        if std::env::var("KEEP").is_ok() {
            let keep = std::env::var("KEEP").unwrap();
            std::fs::copy(&out, format!("{keep}/{}.jsonl", g.name())).unwrap();
        }
    }
}

/// `strict` (the articulated hand) on the planner's grasps of the primitives (seed 0, two
/// per object, every one kept). Those it holds must drop when their fingers are opened
/// flat (then the pregrasp is the grasp, the squeeze target too, and only the palm
/// presses on one side, so a pull away from the palm is unresisted), and when the hand
/// backs 2 cm away along its palm normal so that nothing touches the object any more.
/// Backed away but still touching, or opened flat with its fingers through the mug's
/// handle, a grasp may hold as a hook: measured in `strict` version 3, one of the mug's
/// does each (of 7 held).
#[test]
fn strict_drops_held_grasps_backed_away_or_opened() {
    for engine in sim::built_engines() {
        backed_away_or_opened_drop(engine);
    }
}

fn backed_away_or_opened_drop(engine: &'static dyn sim::Engine) {
    use harness::evaluate::{EvalOptions, Evaluator};
    use harness::hand::HandContext;
    use harness::pose::Pose;
    let set = ObjectSet::primitives();
    let strict = harness::protocol::by_name("strict").unwrap();
    let warn = |_: String| {};
    let ev = Evaluator::new(
        &set,
        strict,
        EvalOptions {
            engine,
            ..EvalOptions::default()
        },
        sim::DecompositionCache::disabled(),
        &warn,
    );
    let dir = tempfile::tempdir().unwrap();
    let ctx = HandContext::new(dir.path().into(), None);
    let held = |r: &GraspRecord| {
        let f = ev.evaluate(r, &ctx).unwrap();
        let sim = f.sim.as_ref().unwrap();
        assert_eq!(sim.sim_mode.as_deref(), Some("actuated"), "{}", r.id);
        sim.success == Some(true)
    };
    let (mut n_held, mut n_clear, mut n_hooked, mut n_flat_hooks) = (0, 0, 0, 0);
    for b in Builtin::ALL {
        let mesh = spec_of(b).load().unwrap();
        for (k, mut rec) in grasps(&Heuristic, b, 2, 0).into_iter().enumerate() {
            rec.id = format!("{}/{k}", b.name());
            rec.object = format!("primitives/{}", b.name());
            if !held(&rec) {
                continue;
            }
            n_held += 1;

            let mut opened = rec.clone();
            opened.hand.hand_pose = Some(vec![0.0; 45]);
            opened.hand.flat_hand_mean = Some(true);
            if held(&opened) {
                // Only a hand whose flat fingers pass through a handle may still hold.
                assert_eq!(
                    b,
                    Builtin::Mug,
                    "{}: {}: held with its fingers flat",
                    engine.name(),
                    rec.id
                );
                n_flat_hooks += 1;
            }

            let mut away = rec.clone();
            let r = Pose::rotation_from_axis_angle(
                away.hand
                    .global_orient
                    .as_deref()
                    .unwrap()
                    .try_into()
                    .unwrap(),
            );
            // The open hand's palm faces -y in its own frame: back is +y, turned.
            let t = away.hand.transl.as_mut().unwrap();
            for i in 0..3 {
                t[i] += 0.02 * r[i][1];
            }
            let (gap, _) = contact_and_depth(&away, &mesh);
            let still_held = held(&away);
            if gap > 0.0 {
                n_clear += 1;
                assert!(
                    !still_held,
                    "{}: {}: held 2 cm away, {gap} m clear",
                    engine.name(),
                    rec.id
                );
            } else if still_held {
                n_hooked += 1;
            }
        }
    }
    // Enough held grasps to test on, most of them clear of the object once backed away,
    // and few hooks. How many of the 10 hold depends on the engine (measured: rapier 7,
    // MuJoCo 3, which pushes out the grasps whose link hulls start millimetres inside
    // the object: docs/protocols.md, Engines); the checks above hold on each.
    let (min_held, min_clear) = if engine.name() == "mujoco" {
        (2, 1)
    } else {
        (5, 3)
    };
    assert!(
        n_held >= min_held,
        "{}: only {n_held} of 10 held",
        engine.name()
    );
    assert!(
        n_clear >= min_clear,
        "{}: {n_clear} backed-away hands clear of the object",
        engine.name()
    );
    assert!(
        n_hooked <= 1,
        "{}: {n_hooked} of {n_held} still held 2 cm back",
        engine.name()
    );
    assert!(
        n_flat_hooks <= 1,
        "{}: {n_flat_hooks} of {n_held} still held with their fingers flat",
        engine.name()
    );
}
