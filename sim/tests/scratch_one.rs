mod common;
use common::*;
use sim::*;
#[test]
fn one() {
    let o = object(&cuboid([0.0; 3], [0.02, 0.03, 0.04]));
    for depth in [-0.001, 0.0, 0.001, 0.003, 0.006] {
        for g in [[0.0, 0.0, -9.8], [0.0, 0.0, 9.8], [9.8, 0.0, 0.0]] {
            let h = icosphere([0.005, 0.005, 0.04 + 0.01 - depth], 0.01, 2);
            let hand = StaticHand::new(&h.0, &h.1).unwrap();
            let r = drop_test(&hand, &o, IDENTITY, [0.0; 3], &DropParams::strict(g)).unwrap();
            let l = drop_test(&hand, &o, IDENTITY, [0.0; 3], &DropParams::legacy(g)).unwrap();
            println!(
                "depth {depth} g {g:?}: strict {:.5} legacy {:.5} {:?}",
                r.translation_m, l.translation_m, l.final_offset
            );
        }
    }
}
