//! Crash safety of the real binary: `eval`, `generate`, `sweep` and `merge` killed
//! (SIGKILL) at 20 seeded moments each and rerun into the same place end with the bytes
//! of an uninterrupted run; a second process on a busy `--out` is refused by the lock;
//! a write that fails leaves no torn record and a rerun completes the run.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use harness::rng::SplitMix64;

use crate::common::{graspbench, p, text};

/// Kill moments per command.
const KILLS: u64 = 20;

/// Every file under `root` (relative path -> bytes), lock files left out: they hold
/// the last holder's process id.
fn snapshot(root: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    fn walk(root: &Path, dir: &Path, out: &mut BTreeMap<PathBuf, Vec<u8>>) {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        for e in entries.flatten() {
            let path = e.path();
            if path.is_dir() {
                walk(root, &path, out);
            } else if !path.to_string_lossy().ends_with(".lock") {
                let rel = path.strip_prefix(root).unwrap().to_path_buf();
                out.insert(rel, std::fs::read(&path).unwrap());
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(root, root, &mut out);
    out
}

fn command(args: &[String]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_graspbench"));
    c.args(args).stdout(Stdio::null()).stderr(Stdio::null());
    c
}

fn run_ok(args: &[String]) {
    let o = graspbench(&args.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(o.status.success(), "{args:?}: {}", text(&o));
}

/// Bytes of the files under `root` while a run writes there (a temporary file may be
/// renamed away between listing and reading it), lock files left out.
fn bytes_under(dir: &Path) -> u64 {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    entries
        .flatten()
        .map(|e| {
            let path = e.path();
            match e.metadata() {
                Ok(m) if m.is_dir() => bytes_under(&path),
                Ok(m) if !path.to_string_lossy().ends_with(".lock") => m.len(),
                _ => 0,
            }
        })
        .sum()
}

/// Runs `args` once uninterrupted (after `reset`), then 20 times killed at a seeded
/// moment and rerun to the end: `compare`'s files must equal the uninterrupted run's
/// every time. A moment is a share of the uninterrupted run's output, drawn by seed
/// from [0, 1): the kill comes as soon as that much is written under `compare` (at
/// once for a share of 0), so that it lands in the middle of the work whatever the
/// machine's load. Unless the run is too short to hit (`merge`: milliseconds), at least
/// half the kills must come before it has finished.
fn killed_and_rerun(name: &str, args: &[String], compare: &Path, reset: &dyn Fn(), short: bool) {
    reset();
    run_ok(args);
    let want = snapshot(compare);
    assert!(!want.is_empty(), "{name}: the run wrote nothing");
    let total: u64 = want.values().map(|b| b.len() as u64).sum();
    let mut interrupted = 0;
    for seed in 0..KILLS {
        reset();
        let at = (total as f64 * SplitMix64::seeded(seed).next_f64()) as u64;
        let mut child = command(args).spawn().unwrap();
        let running = loop {
            if child.try_wait().unwrap().is_some() {
                break false;
            }
            if bytes_under(compare) >= at {
                break true;
            }
            std::thread::sleep(std::time::Duration::from_millis(1));
        };
        child.kill().unwrap();
        child.wait().unwrap();
        interrupted += running as u64;
        run_ok(args);
        let got = snapshot(compare);
        assert_eq!(
            got.keys().collect::<Vec<_>>(),
            want.keys().collect::<Vec<_>>(),
            "{name}, seed {seed}: killed after {at} of {total} bytes, the rerun left other files"
        );
        for (file, bytes) in &want {
            assert!(
                got[file] == *bytes,
                "{name}, seed {seed}: killed after {at} of {total} bytes, {} differs after the rerun",
                file.display()
            );
        }
    }
    eprintln!("{name}: {interrupted} of {KILLS} kills came before the run's end");
    assert!(
        short || interrupted >= KILLS / 2,
        "only {interrupted} of {KILLS} kills interrupted {name}"
    );
}

fn args(list: &[&str]) -> Vec<String> {
    list.iter().map(|s| s.to_string()).collect()
}

/// `eval` of `grasps` into `out` under `grasptta`, no drop test, one thread (so that the
/// results go out in several chunks).
fn eval_args(grasps: &Path, out: &Path) -> Vec<String> {
    args(&[
        "eval",
        "--objects",
        "builtin:primitives",
        "--grasps",
        p(grasps),
        "--out",
        p(out),
        "--protocol",
        "grasptta",
        "--no-sim",
        "--threads",
        "1",
    ])
}

/// `generate --method random` of `n` grasps per built-in object into `file`, one thread.
fn generate_args(file: &Path, n: usize, seed: u64) -> Vec<String> {
    let (n, seed) = (n.to_string(), seed.to_string());
    args(&[
        "generate",
        "--method",
        "random",
        "--objects",
        "builtin:primitives",
        "-n",
        &n,
        "--seed",
        &seed,
        "--out",
        p(file),
        "--threads",
        "1",
    ])
}

/// The demo's records on the built-in objects, copied `times` over with fresh ids: a
/// grasp file long enough for several of `eval`'s chunks on one thread.
fn long_grasp_file(dir: &Path, times: usize) -> PathBuf {
    let demo =
        harness::demo::write_demo_grasps(&harness::ObjectSet::primitives(), &dir.join("demo"))
            .unwrap();
    let lines: Vec<String> = std::fs::read_to_string(demo)
        .unwrap()
        .lines()
        .map(str::to_string)
        .collect();
    let mut text = String::new();
    for k in 0..times {
        for line in &lines {
            let mut rec: serde_json::Value = serde_json::from_str(line).unwrap();
            rec["id"] = format!("{}-{k}", rec["id"].as_str().unwrap()).into();
            text.push_str(&rec.to_string());
            text.push('\n');
        }
    }
    let path = dir.join("grasps.jsonl");
    std::fs::write(&path, text).unwrap();
    path
}

fn reset(path: &Path) -> impl Fn() + '_ {
    move || {
        let _ = std::fs::remove_dir_all(path);
    }
}

#[test]
fn eval_killed_anywhere_resumes_to_the_same_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let grasps = long_grasp_file(dir.path(), 8);
    let out = dir.path().join("out");
    let a = eval_args(&grasps, &out);
    killed_and_rerun("eval", &a, &out, &reset(&out), false);
}

#[test]
fn generate_killed_anywhere_resumes_to_the_same_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("g");
    let file = out.join("random.jsonl");
    let a = generate_args(&file, 40, 3);
    killed_and_rerun("generate", &a, &out, &reset(&out), false);
}

#[test]
fn sweep_killed_anywhere_resumes_to_the_same_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let grasps = long_grasp_file(dir.path(), 2);
    std::fs::copy(&grasps, dir.path().join("b.jsonl")).unwrap();
    let config = dir.path().join("sweep.toml");
    std::fs::write(
        &config,
        r#"out = "results"

[[methods]]
name = "a"
grasps = "grasps.jsonl"

[[methods]]
name = "b"
grasps = "b.jsonl"

[[objects]]
name = "primitives"
source = "builtin:primitives"
protocols = ["grasptta", "obman"]

[eval]
no_sim = true
"#,
    )
    .unwrap();
    let out = dir.path().join("results");
    let a = args(&["sweep", p(&config), "--threads", "1"]);
    killed_and_rerun("sweep", &a, &out, &reset(&out), false);
}

#[test]
fn merge_killed_anywhere_reruns_to_the_same_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let grasps = long_grasp_file(dir.path(), 4);
    let mut shards = vec![];
    for k in 1..=2 {
        let shard = dir.path().join(format!("shard{k}"));
        run_ok(&args(&[
            "eval",
            "--objects",
            "builtin:primitives",
            "--grasps",
            p(&grasps),
            "--out",
            p(&shard),
            "--protocol",
            "grasptta",
            "--no-sim",
            "--shard",
            &format!("{k}/2"),
        ]));
        shards.push(shard);
    }
    let out = dir.path().join("merged");
    let a = args(&["merge", p(&shards[0]), p(&shards[1]), "--out", p(&out)]);
    // A merge takes milliseconds: most kills land after it ended, which is checked too.
    killed_and_rerun("merge", &a, &out, &reset(&out), true);
}

#[test]
fn a_second_run_on_a_busy_folder_is_refused_naming_the_holder() {
    let dir = tempfile::tempdir().unwrap();
    let grasps = long_grasp_file(dir.path(), 1);
    let out = dir.path().join("out");
    std::fs::create_dir_all(&out).unwrap();
    let eval = |out: &Path| {
        graspbench(&[
            "eval",
            "--objects",
            "builtin:primitives",
            "--grasps",
            p(&grasps),
            "--out",
            p(out),
            "--protocol",
            "grasptta",
            "--no-sim",
        ])
    };
    {
        // This process holds the folder, as a running eval would.
        let _held = harness::lock::lock_folder(&out).unwrap();
        let o = eval(&out);
        let said = text(&o);
        assert_eq!(o.status.code(), Some(2), "{said}");
        assert!(
            said.contains(&format!(
                "another graspbench is writing here (pid {}",
                std::process::id()
            )) && said.contains("another --out"),
            "{said}"
        );
        assert!(
            !out.join("grasps.jsonl").exists(),
            "the refused run wrote results"
        );
    }
    // Released: the same command now runs.
    let o = eval(&out);
    assert!(o.status.success(), "{}", text(&o));

    // Two real processes started together on one file: one is refused, never both
    // writing, and the file is the uninterrupted run's.
    let file = dir.path().join("together.jsonl");
    let gen = generate_args(&file, 200, 1);
    let spawn = || {
        let mut c = Command::new(env!("CARGO_BIN_EXE_graspbench"));
        c.args(&gen).stdout(Stdio::null()).stderr(Stdio::piped());
        c.spawn().unwrap()
    };
    let (first, second) = (spawn(), spawn());
    let outputs = [
        first.wait_with_output().unwrap(),
        second.wait_with_output().unwrap(),
    ];
    let refused: Vec<String> = outputs
        .iter()
        .filter(|o| !o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stderr).into_owned())
        .collect();
    assert_eq!(refused.len(), 1, "{refused:?}");
    assert!(
        refused[0].contains("another graspbench is writing here (pid "),
        "{}",
        refused[0]
    );
    let together = std::fs::read(&file).unwrap();
    std::fs::remove_file(&file).unwrap();
    run_ok(&gen);
    assert!(std::fs::read(&file).unwrap() == together);
}

/// Runs `args` under a file-size limit of `kib` KiB (SIGXFSZ ignored, so a write past
/// it fails with EFBIG as on a full disk).
fn with_file_size_limit(kib: u64, args: &[String]) -> std::process::Output {
    let mut line = format!("ulimit -f {kib}; trap '' XFSZ; exec \"$0\"");
    for (i, _) in args.iter().enumerate() {
        line.push_str(&format!(" \"${{{}}}\"", i + 1));
    }
    Command::new("bash")
        .arg("-c")
        .arg(line)
        .arg(env!("CARGO_BIN_EXE_graspbench"))
        .args(args)
        .output()
        .unwrap()
}

/// Every line of a JSONL file ends in a newline and parses.
fn no_torn_record(path: &Path) {
    let text = std::fs::read_to_string(path).unwrap();
    assert!(
        text.is_empty() || text.ends_with('\n'),
        "{}: torn last line",
        path.display()
    );
    for (i, line) in text.lines().enumerate() {
        serde_json::from_str::<serde_json::Value>(line)
            .unwrap_or_else(|e| panic!("{}:{}: {e}", path.display(), i + 1));
    }
}

/// `eval` exited 2 saying each of `says`, its results folder `out` unfinished (no
/// summary) and with no torn record.
fn stopped_unfinished(o: &std::process::Output, says: &[&str], out: &Path) {
    let said = text(o);
    assert_eq!(o.status.code(), Some(2), "{said}");
    assert!(says.iter().all(|s| said.contains(s)), "{said}");
    no_torn_record(&out.join("grasps.jsonl"));
    assert!(!out.join("summary.json").exists());
}

/// An `eval` run in `dir` once and its folder removed: its arguments, its folder, the
/// bytes it wrote, and the length of its results file.
fn eval_once(dir: &Path) -> (Vec<String>, PathBuf, BTreeMap<PathBuf, Vec<u8>>, u64) {
    let grasps = long_grasp_file(dir, 8);
    let out = dir.join("out");
    let a = eval_args(&grasps, &out);
    run_ok(&a);
    assert!(
        !out.join(harness::lock::LOCK_FILE).exists(),
        "a finished run leaves its lock file"
    );
    let want = snapshot(&out);
    let full = want[Path::new("grasps.jsonl")].len() as u64;
    std::fs::remove_dir_all(&out).unwrap();
    (a, out, want, full)
}

#[test]
fn a_failed_write_exits_with_a_message_and_leaves_no_torn_record() {
    let dir = tempfile::tempdir().unwrap();
    let (a, out, want, full) = eval_once(dir.path());

    // The limit cuts the results file somewhere in its second half.
    let o = with_file_size_limit(full / 1024 * 2 / 3, &a);
    stopped_unfinished(
        &o,
        &[
            "grasps.jsonl: cannot write",
            "rerun the same command to resume",
        ],
        &out,
    );
    run_ok(&a);
    assert!(
        snapshot(&out) == want,
        "the rerun after a failed write differs"
    );

    // The same for a generated grasp file.
    let file = dir.path().join("g").join("random.jsonl");
    let gen = generate_args(&file, 40, 3);
    run_ok(&gen);
    let want = std::fs::read(&file).unwrap();
    std::fs::remove_file(&file).unwrap();
    let o = with_file_size_limit(want.len() as u64 / 1024 / 2, &gen);
    let said = text(&o);
    assert_eq!(o.status.code(), Some(2), "{said}");
    assert!(said.contains("random.jsonl: cannot write"), "{said}");
    no_torn_record(&file);
    run_ok(&gen);
    assert!(
        std::fs::read(&file).unwrap() == want,
        "the rerun after a failed write differs"
    );
}

/// Makes paths read-only while it lives: `chattr +i` (which binds root too, as the
/// tests may run as root), or, where that is refused, `chmod a-w` (which binds anyone
/// else). Undone on drop, so a failed assertion leaves a removable folder.
struct ReadOnly(Vec<PathBuf>);

impl ReadOnly {
    fn new(paths: Vec<PathBuf>) -> ReadOnly {
        let chattr = Command::new("chattr")
            .arg("+i")
            .args(&paths)
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success());
        if !chattr {
            let root = Command::new("id").arg("-u").output().unwrap().stdout == b"0\n";
            assert!(!root, "cannot make a folder read-only here: chattr +i is refused and root writes through chmod");
            for path in &paths {
                let mut perm = std::fs::metadata(path).unwrap().permissions();
                perm.set_readonly(true);
                std::fs::set_permissions(path, perm).unwrap();
            }
        }
        ReadOnly(paths)
    }
}

impl Drop for ReadOnly {
    fn drop(&mut self) {
        let _ = Command::new("chattr").arg("-i").args(&self.0).status();
        for path in &self.0 {
            use std::os::unix::fs::PermissionsExt;
            let mode = if path.is_dir() { 0o755 } else { 0o644 };
            let _ = std::fs::set_permissions(path, std::fs::Permissions::from_mode(mode));
        }
    }
}

/// A run stopped part-way (by a failed write, its lock file left as by a kill), then
/// rerun into a folder made read-only: with its files writable (only new files fail:
/// the summary's temporary), and with its files read-only too (the lock fails first). Each exits 2 naming the file and
/// what to do, leaves no torn record, and once the folder is writable again a rerun
/// ends with the uninterrupted bytes.
#[test]
fn a_read_only_folder_exits_with_a_message_and_a_rerun_completes() {
    let dir = tempfile::tempdir().unwrap();
    let (a, out, want, full) = eval_once(dir.path());
    assert_eq!(
        with_file_size_limit(full / 1024 / 2, &a).status.code(),
        Some(2)
    );
    let part = snapshot(&out);
    assert!(part[Path::new("grasps.jsonl")].len() as u64 > 0);

    // As a killed run leaves it: the lock file, unlocked.
    std::fs::write(out.join(harness::lock::LOCK_FILE), "").unwrap();
    let files: Vec<PathBuf> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    for (paths, says) in [
        (vec![out.clone()], "summary.json: cannot write"),
        (
            files.into_iter().chain([out.clone()]).collect(),
            ".graspbench.lock: cannot open the lock file",
        ),
    ] {
        let guard = ReadOnly::new(paths);
        let o = graspbench(&a.iter().map(String::as_str).collect::<Vec<_>>());
        drop(guard);
        stopped_unfinished(&o, &[says, "writable", "rerun"], &out);
    }
    run_ok(&a);
    assert!(
        snapshot(&out) == want,
        "the rerun after a read-only folder differs"
    );
}
