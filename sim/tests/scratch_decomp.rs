mod common;
use common::*;
use sim::*;
#[test]
fn scratch() {
    for res in [16, 32, 64, 128] {
        for (name, mesh) in [
            ("box", cuboid([0.0; 3], [0.02, 0.03, 0.04])),
            ("sphere", icosphere([0.0; 3], 0.035, 3)),
        ] {
            let t = std::time::Instant::now();
            let d = decompose(
                &mesh.0,
                &mesh.1,
                &DecompositionParams {
                    resolution: res,
                    ..Default::default()
                },
            )
            .unwrap();
            let ms = t.elapsed().as_secs_f64() * 1e3;
            let o = ObjectBody::new(&d, vertex_mean(&mesh.0), None).unwrap();
            println!(
                "{name} res {res}: {} hulls, volume {:.3e}, {ms:.0} ms, pts {:?}",
                d.hulls.len(),
                o.hull_volume(),
                d.hulls.iter().map(|h| h.len()).collect::<Vec<_>>()
            );
        }
    }
}
