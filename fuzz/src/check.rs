//! Running one input through a target as the bounded run needs: on a thread of its own
//! under a time limit, so that a hang fails as surely as a panic, and with the input
//! saved where it can be replayed and added to the regressions.

use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::Duration;

/// How long one input may take in a debug build before it counts as a hang.
pub const TIME_LIMIT: Duration = Duration::from_secs(5);

/// Why an input failed: its target, what happened, and where it was saved.
#[derive(Debug)]
pub struct Failure {
    /// The target's name.
    pub target: String,
    /// `panicked: MESSAGE` or `took more than 5 s`.
    pub what: String,
    /// The input's bytes, as a file to replay (`scripts/fuzz.sh` or the test) or copy
    /// into `fuzz/regressions/TARGET/`.
    pub saved: PathBuf,
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "target `{t}` {} on the input saved as {} (hex beside it); copy it into \
             fuzz/regressions/{t}/ and replay it with `cargo test -p graspbench-fuzz --test it \
             replay::`, or under libFuzzer with `scripts/fuzz.sh {t} --replay FILE`",
            self.what,
            self.saved.display(),
            t = self.target,
        )
    }
}

/// Runs `target` on `data` within [`TIME_LIMIT`]; a panic or a hang saves the input
/// under `save_dir` as `TARGET-HASH` (raw) and `TARGET-HASH.hex`.
pub fn run(name: &str, target: fn(&[u8]), data: &[u8], save_dir: &Path) -> Result<(), Failure> {
    let (done, wait) = mpsc::channel();
    let input = data.to_vec();
    std::thread::spawn(move || {
        let outcome = std::panic::catch_unwind(|| target(&input));
        let _ = done.send(outcome.map_err(|p| panic_message(&*p)));
    });
    let what = match wait.recv_timeout(TIME_LIMIT) {
        Ok(Ok(())) => return Ok(()),
        Ok(Err(message)) => format!("panicked: {message}"),
        Err(_) => format!("took more than {} s", TIME_LIMIT.as_secs()),
    };
    Err(Failure {
        target: name.to_string(),
        what,
        saved: save(name, data, save_dir),
    })
}

fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "a panic without a message".into())
}

/// Saves a failing input as raw bytes and as hex; its name is its FNV-1a hash.
fn save(name: &str, data: &[u8], dir: &Path) -> PathBuf {
    let hash = data.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x100_0000_01b3)
    });
    let path = dir.join(format!("{name}-{hash:016x}"));
    let hex: String = data.iter().map(|b| format!("{b:02x}")).collect();
    let written = std::fs::create_dir_all(dir)
        .and_then(|()| std::fs::write(&path, data))
        .and_then(|()| std::fs::write(path.with_extension("hex"), hex));
    if let Err(e) = written {
        eprintln!("cannot save the failing input in {}: {e}", dir.display());
    }
    path
}
