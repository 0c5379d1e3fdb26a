//! The HTML report in a real browser (headless Chromium): run by
//! `scripts/html-check.sh`, which installs Chromium; ignored by `cargo test`, since a
//! fresh machine has no browser.

use std::path::PathBuf;
use std::process::Command;

#[test]
#[ignore = "needs Chromium: run scripts/html-check.sh"]
fn html_report_renders_in_chromium() {
    let chromium = std::env::var("CHROMIUM").unwrap_or_else(|_| "chromium".into());
    let out = std::env::var("GRASPBENCH_HTML_CHECK_OUT")
        .map(PathBuf::from)
        .unwrap_or_else(|_| std::env::temp_dir().join("graspbench-html-check"));
    std::fs::create_dir_all(&out).unwrap();
    let demo = out.join("demo");
    let bin = env!("CARGO_BIN_EXE_graspbench");
    let run = |args: &[&str]| {
        let o = Command::new(bin).args(args).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    run(&["demo", "--out", demo.to_str().unwrap()]);
    let html = out.join("report.html");
    // The demo's folder holds one results folder per protocol.
    run(&[
        "report",
        demo.to_str().unwrap(),
        "--out",
        html.to_str().unwrap(),
    ]);
    let url = format!("file://{}", html.display());
    let browser = |extra: &[&str]| {
        let mut args = vec![
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--hide-scrollbars",
            // No network: the page is a local file, and CI machines reach no Google hosts.
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--no-first-run",
        ];
        args.extend_from_slice(extra);
        args.push(&url);
        let o = Command::new(&chromium)
            .args(&args)
            .output()
            .unwrap_or_else(|e| {
                panic!("cannot run {chromium} ({e}); run scripts/html-check.sh, or set CHROMIUM")
            });
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        o
    };

    // The DOM as Chromium parsed it: both tables, their rows, the inline plots and the
    // embedded contact maps survived parsing (no unbalanced markup swallowed them).
    let dom = String::from_utf8(browser(&["--dump-dom"]).stdout).unwrap();
    assert_eq!(dom.matches("<table>").count(), 2, "tables");
    assert_eq!(
        dom.matches("<tr>").count(),
        2 * (1 + 7),
        "header + 7 methods per table"
    );
    assert!(dom.matches("<svg").count() >= 4, "plots");
    assert!(dom.contains("data:image/png;base64,"), "contact map");

    // A screenshot: the page is drawn (not blank) and its plots are in colour.
    let png = out.join("report.png");
    let shot = format!("--screenshot={}", png.display());
    browser(&[&shot, "--window-size=1400,2400"]);
    let img = image::open(&png).unwrap().to_rgb8();
    assert_eq!(img.dimensions(), (1400, 2400));
    let coloured = img
        .pixels()
        .filter(|p| {
            let [r, g, b] = p.0;
            r.max(g).max(b) - r.min(g).min(b) > 60
        })
        .count();
    assert!(
        coloured > 2000,
        "only {coloured} coloured pixels: plots did not render"
    );
    println!("screenshot: {}", png.display());
}
