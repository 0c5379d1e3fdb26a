mod common;
use common::*;
use sim::{drop_test, DropParams, ObjectBody, StaticHand};
use std::io::Write;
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
fn random_hand(mesh: &Mesh, rng: &mut Rng) -> (StaticHand, Mesh) {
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
    (StaticHand::new(&v, &f).unwrap(), (v, f))
}


fn write_obj(path: &str, m: &Mesh) {
    let mut f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    for v in &m.0 { writeln!(f, "v {:.9} {:.9} {:.9}", v[0], v[1], v[2]).unwrap(); }
    for t in &m.1 { writeln!(f, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1).unwrap(); }
}

#[test]
#[ignore]
fn dump() {
    let dir = "/tmp/cmp"; let tag = std::env::var("X_TAG").unwrap_or_default();
    std::fs::create_dir_all(dir).unwrap();
    let meshes = [
        cuboid([0.0; 3], [0.02, 0.03, 0.04]),
        icosphere([0.0; 3], 0.035, 3),
        torus(0.04, 0.015, 48, 12),
    ];
    for (k, m) in meshes.iter().enumerate() { write_obj(&format!("{dir}/obj{k}.obj"), m); }
    let objects: Vec<ObjectBody> = meshes.iter().map(object).collect();
    let mut rng = Rng(0x1234_5678_9abc_def1);
    let mut out = Vec::new();
    for i in 0..150 {
        let k = rng.below(meshes.len());
        let (hand, hm) = random_hand(&meshes[k], &mut rng);
        write_obj(&format!("{dir}/hand{i}.obj"), &hm);
        let mut gravity = [0.0; 3];
        gravity[rng.below(3)] = if rng.uniform() < 0.5 { 9.8 } else { -9.8 };
        let l150 = drop_test(&hand, &objects[k], IDENTITY, [0.0; 3], &DropParams::legacy(gravity)).unwrap();
        let l50 = drop_test(&hand, &objects[k], IDENTITY, [0.0; 3], &DropParams { solver_iterations: 50, ..DropParams::legacy(gravity) }).unwrap();
        let s = drop_test(&hand, &objects[k], IDENTITY, [0.0; 3], &DropParams { steps: 240, ..DropParams::legacy(gravity) }).unwrap();
        out.push(format!("{{\"id\": {i}, \"object\": \"obj{k}.obj\", \"hand\": \"hand{i}.obj\", \"gravity\": {gravity:?}, \"legacy150\": {}, \"legacy50\": {}, \"legacy240\": {}}}", l150.translation_m, l50.translation_m, s.translation_m));
    }
    std::fs::write(format!("{dir}/rapier{tag}.json"), format!("[{}]", out.join(",\n"))).unwrap();
}

#[test]
#[ignore]
fn dump_torus() {
    let mesh = torus(0.04, 0.015, 64, 16);
    write_obj("/tmp/cmp/torus.obj", &mesh);
    let tip = 0.012;
    let reach = 0.04 + 0.015 + tip - 0.0015;
    let fingers: Vec<Mesh> = (0..5).map(|k| { let a = std::f64::consts::TAU * f64::from(k) / 5.0; icosphere([reach * a.cos(), reach * a.sin(), 0.0], tip, 2) }).collect();
    write_obj("/tmp/cmp/torus_hand.obj", &merge(&fingers));
}
