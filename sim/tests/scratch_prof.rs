mod common;
use common::*;
use sim::*;
#[test]
fn prof() {
    let mesh = torus(0.04, 0.015, 48, 12);
    let o = object(&mesh);
    let tip = 0.01;
    let reach = 0.04 + 0.015 + tip - 0.003;
    let fingers: Vec<Mesh> = (0..4)
        .map(|k| {
            let a = std::f64::consts::TAU * f64::from(k) / 4.0 + 0.3;
            icosphere([reach * a.cos(), reach * a.sin(), 0.002], tip, 2)
        })
        .collect();
    let h = merge(&fingers);
    let hand = StaticHand::new(&h.0, &h.1).unwrap();
    let p = DropParams::legacy([0.0, 0.0, -9.8]);
    let t = std::time::Instant::now();
    let mut r = None;
    for _ in 0..50 {
        r = Some(drop_test(&hand, &o, IDENTITY, [0.0; 3], &p).unwrap());
    }
    println!(
        "{} hulls; {:?} per drop; {:?}",
        o.hull_count(),
        t.elapsed() / 50,
        r
    );
    let p1 = DropParams {
        solver_iterations: 1,
        ..p.clone()
    };
    let t = std::time::Instant::now();
    for _ in 0..50 {
        r = Some(drop_test(&hand, &o, IDENTITY, [0.0; 3], &p1).unwrap());
    }
    println!("1 iteration: {:?} per drop; {:?}", t.elapsed() / 50, r);
}
