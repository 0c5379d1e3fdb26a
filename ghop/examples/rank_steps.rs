//! Experiment: the ranking score per respaced step, for reading which steps separate
//! grasps. `cargo run --release -p ghop --example rank_steps -- SET GRASPS STEPS DRAWS [WEIGHTS]`
//! prints `id,step,score` (shared noise, seed 0).

use ghop::rank::{Noise, ObjectRanker, RankOptions};
use harness::hand::HandContext;

fn main() -> anyhow::Result<()> {
    let a: Vec<String> = std::env::args().collect();
    let set = harness::ObjectSet::open(&a[1])?;
    let steps: Vec<usize> = a[3].split(',').map(|s| s.parse().unwrap()).collect();
    let draws: usize = a[4].parse()?;
    let dev = candle_core::Device::Cpu;
    let prior = match a.get(5) {
        Some(p) => ghop::prior::Prior::load(std::path::Path::new(p), &dev)?,
        None => ghop::prior::Prior::shipped(&dev)?,
    };
    let text = std::fs::read_to_string(&a[2])?;
    let recs: Vec<_> = text
        .lines()
        .map(|l| harness::grasp::parse_line(l).unwrap())
        .collect();
    let mut current: Option<(String, ObjectRanker)> = None;
    println!("id,step,score");
    for rec in &recs {
        if current.as_ref().is_none_or(|(o, _)| o != &rec.object) {
            let spec = set.get(&rec.object).unwrap().clone();
            let mesh = spec.load()?;
            current = Some((rec.object.clone(), ObjectRanker::new(&prior, &spec, &mesh)?));
        }
        let ranker = &current.as_ref().unwrap().1;
        for &s in &steps {
            let opts = RankOptions {
                steps: vec![s],
                draws,
                seed: 0,
                noise: Noise::Shared,
            };
            let v = ranker.score(rec, &HandContext::default(), &opts)?;
            println!("{},{s},{v}", rec.id);
        }
    }
    Ok(())
}
