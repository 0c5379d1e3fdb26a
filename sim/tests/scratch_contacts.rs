mod common;
use common::*;
use rapier3d::parry::shape::TriMeshFlags;
use rapier3d::prelude::*;

fn run(flags: TriMeshFlags, depth: f32, ball: bool) {
    let h = icosphere([0.005, 0.005, 0.04 + 0.01 - depth as f64], 0.01, 2);
    let pts: Vec<Vector> =
        h.0.iter()
            .map(|p| Vector::new(p[0] as f32, p[1] as f32, p[2] as f32))
            .collect();
    let mut world = PhysicsWorld::new();
    world.gravity = Vector::new(0.0, 0.0, -9.8);
    world.integration_parameters.dt = 1.0 / 240.0;
    world.integration_parameters.friction_in_bias_pass = true;
    world.integration_parameters.normalized_prediction_distance = 0.002;
    let hand = if ball {
        ColliderBuilder::ball(0.01).translation(Vector::new(0.005, 0.005, 0.05 - depth))
    } else {
        ColliderBuilder::trimesh_with_flags(pts, h.1.clone(), flags).unwrap()
    };
    world.insert_collider(
        hand.friction(3.0)
            .friction_combine_rule(CoefficientCombineRule::Multiply),
        None,
    );
    let b = world.insert_body(RigidBodyBuilder::dynamic().can_sleep(false));
    world.insert_collider(
        ColliderBuilder::cuboid(0.02, 0.03, 0.04)
            .friction(3.0)
            .density(500.0),
        Some(b),
    );
    for step in 0..240 {
        world.step();
        if step == 0 {
            for pair in world.contact_pairs() {
                for m in pair.solver_manifolds() {
                    let n = m.data.normal;
                    print!("n=({:.2},{:.2},{:.2}) d=[", n.x, n.y, n.z);
                    for c in &m.data.solver_contacts {
                        print!("{:.4} ", c.dist);
                    }
                    println!("]");
                }
            }
        }
    }
    println!(
        "flags {flags:?} depth {depth} ball {ball}: z moved {:.5}",
        world.bodies[b].translation().z
    );
}

#[test]
fn contacts() {
    run(TriMeshFlags::ORIENTED, 0.003, true);
    run(TriMeshFlags::ORIENTED, 0.003, false);
    run(TriMeshFlags::empty(), 0.003, false);
    run(
        TriMeshFlags::ORIENTED | TriMeshFlags::FIX_INTERNAL_EDGES,
        0.003,
        false,
    );
}
