//! Build script shared by the packages whose binaries and tests link MuJoCo (`sim`,
//! `harness`, `baselines`, `graspbench`): with the `mujoco` feature, an rpath to the folder that
//! `MUJOCO_DYNAMIC_LINK_DIR` names (scripts/mujoco.sh prints it), so that the built
//! programs find `libmujoco.so` without `LD_LIBRARY_PATH`. Without the feature it
//! does nothing. Cargo passes link arguments from a build script only to its own
//! package's targets, hence one file named by each package.

fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    if std::env::var_os("CARGO_FEATURE_MUJOCO").is_none() {
        return;
    }
    match std::env::var("MUJOCO_DYNAMIC_LINK_DIR") {
        Ok(dir) => println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}"),
        Err(_) => panic!(
            "the `mujoco` feature needs MUJOCO_DYNAMIC_LINK_DIR: run `eval \"$(bash scripts/mujoco.sh)\"` \
             (it fetches MuJoCo 3.17.0 from PyPI and prints the variable), then build again"
        ),
    }
}
