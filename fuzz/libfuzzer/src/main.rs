//! One libFuzzer binary for every target: `GRASPBENCH_FUZZ_TARGET` names the one to
//! run (scripts/fuzz.sh sets it).

#![no_main]

use std::sync::OnceLock;

fn target() -> fn(&[u8]) {
    static TARGET: OnceLock<fn(&[u8])> = OnceLock::new();
    *TARGET.get_or_init(|| {
        let name = std::env::var("GRASPBENCH_FUZZ_TARGET").unwrap_or_default();
        graspbench_fuzz::target(&name).unwrap_or_else(|| {
            let names: Vec<&str> = graspbench_fuzz::TARGETS.iter().map(|(n, _)| *n).collect();
            eprintln!(
                "set GRASPBENCH_FUZZ_TARGET to one of: {} (scripts/fuzz.sh does)",
                names.join(", ")
            );
            std::process::exit(2)
        })
    })
}

libfuzzer_sys::fuzz_target!(|data: &[u8]| target()(data));
