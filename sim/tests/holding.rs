//! Contacts: a pinched box is held, a box touching one slab drops, a ball on a floor rests.

mod common;

use common::*;
use sim::{drop_test, DropParams, DropResult, StaticHand};

const HALF: f64 = 0.02; // the object: a 4 cm cube at the origin
const SLAB: [f64; 3] = [0.01, 0.04, 0.04]; // slab half extents: 2 cm thick, larger than the cube

/// Slabs on the +x (and, when `both`, the -x) side, each sunk `depth` into the cube.
fn slabs(both: bool, depth: f64) -> StaticHand {
    let x = HALF + SLAB[0] - depth;
    let mut parts = vec![cuboid([x, 0.0, 0.0], SLAB)];
    if both {
        parts.push(cuboid([-x, 0.0, 0.0], SLAB));
    }
    let (v, f) = merge(&parts);
    StaticHand::new(&v, &f).unwrap()
}

fn drop(hand: &StaticHand, params: &DropParams) -> DropResult {
    static OBJ: std::sync::OnceLock<sim::ObjectBody> = std::sync::OnceLock::new();
    let object = OBJ.get_or_init(|| object(&cuboid([0.0; 3], [HALF; 3])));
    drop_test(hand, object, IDENTITY, [0.0; 3], params).unwrap()
}

#[test]
fn explore() {
    let t = std::time::Instant::now();
    drop(
        &slabs(true, 0.001),
        &DropParams {
            steps: 0,
            ..DropParams::legacy([0.0; 3])
        },
    );
    println!("decompose {:?}", t.elapsed());
    for depth in [0.0005, 0.0015] {
        for both in [true, false] {
            let t = std::time::Instant::now();
            let l = drop(&slabs(both, depth), &DropParams::legacy([0.0, 0.0, -9.8]));
            let tl = t.elapsed();
            let t = std::time::Instant::now();
            let s = drop(&slabs(both, depth), &DropParams::strict([0.0, 0.0, -9.8]));
            let ts = t.elapsed();
            println!("depth {depth} both {both}: legacy {:.4} m {:.3} rad {tl:?} | strict {:.4} m {:.3} rad {ts:?}", l.translation_m, l.rotation_rad, s.translation_m, s.rotation_rad);
        }
    }
}
