//! Opens the rendered pages in headless Chromium: a screenshot that is not blank, and every
//! `<img>` loaded (none broken). Needs the `chromium` binary, so it is ignored by default;
//! `.ci/run` installs Chromium and runs
//! `cargo test -p rampguard-report --test browser -- --ignored`.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::*;
use rampguard_report::{RenderedReport, render_campaign, render_design, render_run};

const WINDOW: (u32, u32) = (1280, 2000);

fn chromium() -> PathBuf {
    for cand in ["chromium", "/usr/bin/chromium", "chromium-browser"] {
        let ok = Command::new(cand)
            .arg("--version")
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success());
        if ok {
            return PathBuf::from(cand);
        }
    }
    panic!("chromium not found (apt-get install -y chromium); this test is run by .ci/run");
}

/// Runs headless Chromium on `page` with `extra` arguments; returns stdout. Kills it after 120 s.
fn run_chromium(page: &Path, extra: &[String], tag: &str) -> String {
    let profile = fresh_dir(&format!("chromium-profile-{tag}"));
    let url = format!("file://{}", page.display());
    let mut cmd = Command::new(chromium());
    cmd.args([
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-background-networking",
        "--disable-component-update",
        "--no-first-run",
        "--hide-scrollbars",
    ])
    .arg(format!("--user-data-dir={}", profile.display()))
    .arg(format!("--window-size={},{}", WINDOW.0, WINDOW.1))
    .args(extra)
    .arg(&url)
    .stdin(Stdio::null())
    .stdout(Stdio::piped())
    .stderr(Stdio::piped());
    let mut child = cmd.spawn().expect("spawn chromium");
    // Read the pipes on threads so a full pipe cannot block the browser.
    let mut so = child.stdout.take().unwrap();
    let mut se = child.stderr.take().unwrap();
    let t_out = std::thread::spawn(move || {
        let mut s = String::new();
        std::io::Read::read_to_string(&mut so, &mut s).ok();
        s
    });
    let t_err = std::thread::spawn(move || {
        let mut s = String::new();
        std::io::Read::read_to_string(&mut se, &mut s).ok();
        s
    });
    let start = Instant::now();
    let status = loop {
        if let Some(st) = child.try_wait().expect("wait chromium") {
            break st;
        }
        if start.elapsed() > Duration::from_secs(120) {
            let _ = child.kill();
            let _ = child.wait();
            panic!("chromium on {url} did not finish in 120 s");
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    let out = t_out.join().unwrap_or_default();
    let err = t_err.join().unwrap_or_default();
    assert!(
        status.success(),
        "chromium failed on {url}: {status}\n{err}"
    );
    let _ = std::fs::remove_dir_all(&profile);
    out
}

/// A copy of the page with a script that counts broken images into the title once loaded.
fn check_page(html: &Path) -> PathBuf {
    let text = std::fs::read_to_string(html).unwrap();
    let script = "<script>window.addEventListener('load', () => { \
        const imgs = [...document.images]; \
        const bad = imgs.filter(i => !i.complete || i.naturalWidth === 0).length; \
        const blank = document.body.innerText.trim().length === 0; \
        document.title = 'broken:' + bad + ' of:' + imgs.length + ' blank:' + blank; });</script>";
    let i = text.rfind("</body>").expect("page has </body>");
    let copy = format!("{}{script}\n{}", &text[..i], &text[i..]);
    let path = html.with_file_name("browser-check.html");
    std::fs::write(&path, copy).unwrap();
    path
}

fn dumped_title(dom: &str) -> String {
    let a = dom
        .find("<title>")
        .map(|i| i + 7)
        .expect("dumped DOM has <title>");
    let b = dom[a..].find("</title>").expect("</title>") + a;
    dom[a..b].to_string()
}

/// Screenshot: a PNG of the window size, and larger than a blank page would compress to.
fn assert_screenshot(rep: &RenderedReport, tag: &str) {
    let dir = fresh_dir(&format!("shot-{tag}"));
    let shot = dir.join("shot.png");
    run_chromium(
        &rep.html,
        &[format!("--screenshot={}", shot.display())],
        tag,
    );
    let bytes = std::fs::read(&shot).unwrap_or_else(|e| panic!("{}: {e}", shot.display()));
    assert_eq!(png_size(&bytes), Some(WINDOW), "screenshot size");
    // A blank 1280x2000 page compresses to a few KB; plots and tables give far more.
    assert!(
        bytes.len() > 40_000,
        "screenshot of {} looks blank ({} bytes)",
        rep.html.display(),
        bytes.len()
    );
}

/// The DOM after load: no broken image, as many images as plots written, text present.
fn assert_images_load(rep: &RenderedReport, tag: &str) {
    let page = check_page(&rep.html);
    let dom = run_chromium(
        &page,
        &[
            "--dump-dom".to_string(),
            "--virtual-time-budget=10000".to_string(),
            "--run-all-compositor-stages-before-draw".to_string(),
        ],
        tag,
    );
    let title = dumped_title(&dom);
    assert_eq!(
        title,
        format!("broken:0 of:{} blank:false", rep.plots.len()),
        "{}",
        rep.html.display()
    );
    assert_eq!(dom.matches("<img ").count(), rep.plots.len());
}

#[test]
#[ignore = "needs chromium (installed by .ci/run)"]
fn run_report_loads_in_headless_chromium() {
    let dir = fresh_dir("browser-run");
    write_run(&dir, true, true);
    let rep = render_run(&dir).unwrap();
    assert_eq!(rep.plots.len(), 6);
    assert_screenshot(&rep, "run");
    assert_images_load(&rep, "run");
}

#[test]
#[ignore = "needs chromium (installed by .ci/run)"]
fn campaign_and_design_reports_load_in_headless_chromium() {
    let dir = fresh_dir("browser-campaign");
    write_campaign(&dir, true, true);
    let rep = render_campaign(&dir).unwrap();
    assert_eq!(rep.plots.len(), 3);
    assert_screenshot(&rep, "campaign");
    assert_images_load(&rep, "campaign");

    let dir = fresh_dir("browser-design");
    write_design(&dir, &[1]);
    let rep = render_design(&dir).unwrap();
    assert_eq!(rep.plots.len(), 1);
    assert_screenshot(&rep, "design");
    assert_images_load(&rep, "design");
}

#[test]
#[ignore = "needs chromium (installed by .ci/run)"]
fn a_missing_image_is_caught() {
    // The check itself must fail on a broken page, or it proves nothing.
    let dir = fresh_dir("browser-broken");
    write_run(&dir, true, false);
    let rep = render_run(&dir).unwrap();
    std::fs::remove_file(&rep.plots[0].path).unwrap();
    let page = check_page(&rep.html);
    let dom = run_chromium(
        &page,
        &[
            "--dump-dom".to_string(),
            "--virtual-time-budget=10000".to_string(),
        ],
        "broken",
    );
    assert!(
        dumped_title(&dom).starts_with("broken:1 "),
        "{}",
        dumped_title(&dom)
    );
}
