//! `goat-validate --html DIR`: the report of a 1,000-frame goat-synth dataset with planted
//! problems and a hostile scene name, checked as text (escaping, links, bounds, determinism, the
//! output rules) and in a real headless browser (Debian's Chromium, installed by `tools/test.sh`
//! where it can be; missing under `CI=true` is a failure): it renders, logs nothing to the
//! console, every image decodes, and it has loaded in under 2 s.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::common::{assert_code, available, bin, run, stderr, synth};

/// A scene directory name that is markup in every way that matters.
const HOSTILE: &str = "<img src=x onerror=alert(1)>\"'&-perfect";

/// The browser: `$GOAT_CHROMIUM`, or `chromium` / `chromium-browser` on PATH.
fn chromium() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("GOAT_CHROMIUM") {
        return Some(PathBuf::from(p));
    }
    ["chromium", "chromium-browser", "google-chrome"]
        .into_iter()
        .find(|c| {
            Command::new(c)
                .arg("--version")
                .output()
                .is_ok_and(|o| o.status.success())
        })
        .map(PathBuf::from)
}

/// What a headless browser saw of `page`: the DOM after load (with the attributes the page's
/// script sets) and the console lines it logged.
struct Rendered {
    dom: String,
    console: Vec<String>,
}

impl Rendered {
    fn attr(&self, name: &str) -> Option<String> {
        let start = self.dom.find(&format!("{name}=\""))? + name.len() + 2;
        let len = self.dom[start..].find('"')?;
        Some(self.dom[start..start + len].to_string())
    }
}

fn render(browser: &Path, page: &Path) -> Rendered {
    let profile = tempfile::tempdir().unwrap();
    let out = Command::new(browser)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--no-first-run",
            "--enable-logging=stderr",
            "--v=0",
            "--virtual-time-budget=10000",
            "--dump-dom",
        ])
        .arg(format!("--user-data-dir={}", profile.path().display()))
        .arg(format!("file://{}", page.display()))
        .output()
        .expect("run the browser");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    Rendered {
        dom: String::from_utf8_lossy(&out.stdout).into_owned(),
        console: String::from_utf8_lossy(&out.stderr)
            .lines()
            .filter(|l| l.contains(":CONSOLE"))
            .map(str::to_string)
            .collect(),
    }
}

/// 500 SceneFlow and 500 Middlebury 2014 frames; problems planted in 40 + 21 of them, one in
/// the hostile scene; 3 right images replaced by smaller ones (readable frames with a problem).
fn planted(dir: &Path) -> PathBuf {
    let ds = dir.join("ds");
    synth(&ds, 500, 96, 64, 20, "sceneflow,middlebury2014");
    let mb = ds.join("middlebury2014");
    std::fs::rename(mb.join("Synth0003-perfect"), mb.join(HOSTILE)).unwrap();
    let mut pfms: Vec<PathBuf> = walkdir::WalkDir::new(ds.join("sceneflow"))
        .into_iter()
        .flatten()
        .map(|e| e.into_path())
        .filter(|p| p.extension().is_some_and(|x| x == "pfm"))
        .collect();
    pfms.sort();
    for p in &pfms[..40] {
        std::fs::OpenOptions::new()
            .write(true)
            .open(p)
            .unwrap()
            .set_len(500)
            .unwrap();
    }
    let mut scenes: Vec<PathBuf> = std::fs::read_dir(&mb)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .collect();
    scenes.sort();
    // The hostile name sorts first ('<' < 'S'): it is among the truncated ones.
    assert!(scenes[0].ends_with(HOSTILE));
    for s in &scenes[..21] {
        std::fs::OpenOptions::new()
            .write(true)
            .open(s.join("disp0.pfm"))
            .unwrap()
            .set_len(900)
            .unwrap();
    }
    for s in &scenes[100..103] {
        image::RgbImage::new(90, 64)
            .save(s.join("im1.png"))
            .unwrap();
    }
    ds
}

#[test]
fn html_report_of_a_thousand_frames_renders_in_a_browser_escaped_bounded_and_deterministic() {
    let tmp = tempfile::tempdir().unwrap();
    let ds = planted(tmp.path());
    let rep = tmp.path().join("report");
    let o = run(bin("goat-validate").arg(&ds).arg("--html").arg(&rep));
    assert_code(&o, 1);
    let page = rep.join("index.html");
    let html = std::fs::read_to_string(&page).unwrap();

    // Escaped: the hostile key is there only as text.
    assert!(!html.contains("<img src=x"), "unescaped markup in the page");
    assert!(html.contains("&lt;img src=x onerror=alert(1)&gt;&quot;&#39;&amp;-perfect"));
    // Self-contained: no URL but data: ones and the page's own anchors.
    for attr in ["src=\"", "href=\""] {
        for (i, _) in html.match_indices(attr) {
            let v = &html[i + attr.len()..];
            assert!(
                v.starts_with("data:image/") || v.starts_with('#'),
                "external reference {}",
                &v[..v.len().min(60)]
            );
        }
    }
    // Counts: 61 problem frames, each with a card, each problem linked to its frame's card.
    assert_eq!(html.matches("<div class=\"card\" id=\"f").count(), 64);
    for (i, _) in html.match_indices("<a href=\"#f") {
        let id = &html[i + 10..];
        let id = &id[..id.find('"').unwrap()];
        assert!(
            html.contains(&format!("id=\"{id}\"")),
            "dangling link #{id}"
        );
    }
    assert!(html.contains("pfm-length (error)"));
    assert!(html.contains("image-size-mismatch (error)"));
    // Bounded: 6 thumbnail frames per class at most, 3 pictures each.
    let images = html.matches("<img ").count();
    assert!(images > 0 && images <= 6 * 3 * 2, "{images} images");
    assert!(html.len() < 2 << 20, "{} bytes", html.len());
    // The readable frames with a problem show all three pictures, the right image's class
    // without a mark on the left one.
    let strip = &html[html.find("image-size-mismatch (error)").unwrap()..];
    let strip = &strip[..strip.find("</section>").unwrap()];
    assert_eq!(strip.matches("<img ").count(), 9, "{strip}");

    // Deterministic at another thread count; a rerun replaces its own report.
    let o = run(bin("goat-validate")
        .arg(&ds)
        .arg("--html")
        .arg(&rep)
        .env("RAYON_NUM_THREADS", "1"));
    assert_code(&o, 1);
    assert_eq!(std::fs::read_to_string(&page).unwrap(), html);

    // The browser.
    let browser = chromium();
    if available(
        browser.is_some(),
        "no Chromium (tools/test.sh installs Debian's chromium)",
        "no Chromium for the HTML report's browser test",
    ) {
        let browser = browser.unwrap();
        // The harness sees failures: a page with a console error and a broken image.
        let bad = tmp.path().join("bad.html");
        std::fs::write(
            &bad,
            "<!DOCTYPE html><html><body><img src=\"missing.png\"><script>console.error('x');\
             window.addEventListener('load',function(){var b=0;for(var i of document.images)\
             {if(i.naturalWidth===0)b++;}document.documentElement.dataset.brokenImages=String(b);});\
             </script></body></html>",
        )
        .unwrap();
        let r = render(&browser, &bad);
        assert_eq!(r.console.len(), 1, "{:?}", r.console);
        assert_eq!(r.attr("data-broken-images").as_deref(), Some("1"));

        let r = render(&browser, &page);
        assert!(r.console.is_empty(), "console: {:?}", r.console);
        assert_eq!(r.attr("data-ready").as_deref(), Some("1"), "did not load");
        assert_eq!(r.attr("data-broken-images").as_deref(), Some("0"));
        assert_eq!(r.attr("data-images"), Some(images.to_string()));
        let ms: u64 = r.attr("data-load-ms").unwrap().parse().unwrap();
        println!(
            "report of 1000 frames loaded in {ms} ms ({} bytes)",
            html.len()
        );
        assert!(ms < 2000, "loaded in {ms} ms");
        // The content security policy held: the page's own script ran (it set the attributes),
        // nothing else was refused (that would be a console line).
        assert!(r.dom.contains("goat-validate report"));
    }
}

#[test]
fn html_report_follows_the_output_rules() {
    let tmp = tempfile::tempdir().unwrap();
    let ds = tmp.path().join("ds");
    synth(&ds, 2, 96, 64, 20, "middlebury2014");
    // Inside the dataset: refused unless asked, and nothing is written.
    let inside = ds.join("report");
    let o = run(bin("goat-validate").arg(&ds).arg("--html").arg(&inside));
    assert_code(&o, 2);
    assert!(stderr(&o).contains("--html-inside-root"), "{}", stderr(&o));
    assert!(!inside.exists());
    let o = run(bin("goat-validate")
        .arg(&ds)
        .args(["--html-inside-root", "--html"])
        .arg(&inside));
    assert_code(&o, 0);
    assert!(goat_data::validate::is_html_report(
        &inside.join("index.html")
    ));
    // A user's index.html is never replaced.
    let theirs = tmp.path().join("site");
    std::fs::create_dir(&theirs).unwrap();
    std::fs::write(theirs.join("index.html"), "<!DOCTYPE html><p>mine</p>").unwrap();
    let o = run(bin("goat-validate").arg(&ds).arg("--html").arg(&theirs));
    assert_code(&o, 2);
    assert!(
        stderr(&o).contains("not a goat-validate report"),
        "{}",
        stderr(&o)
    );
    assert_eq!(
        std::fs::read_to_string(theirs.join("index.html")).unwrap(),
        "<!DOCTYPE html><p>mine</p>"
    );
    // --junit onto the page: refused before anything is written.
    let rep = tmp.path().join("rep");
    let o = run(bin("goat-validate")
        .arg(&ds)
        .arg("--html")
        .arg(&rep)
        .arg("--junit")
        .arg(rep.join("x/../index.html")));
    assert_code(&o, 2);
    assert!(stderr(&o).contains("--html and --junit"), "{}", stderr(&o));
    assert!(!rep.join("index.html").exists());
    // A file for DIR.
    let o = run(bin("goat-validate")
        .arg(&ds)
        .arg("--html")
        .arg(theirs.join("index.html")));
    assert_code(&o, 2);
    assert!(stderr(&o).contains("this is a file"), "{}", stderr(&o));
    // A shard directory has no frames to show.
    let shards = tmp.path().join("shards");
    std::fs::create_dir(&shards).unwrap();
    std::fs::write(shards.join("index.json"), "{}").unwrap();
    let o = run(bin("goat-validate")
        .arg(&shards)
        .arg("--html")
        .arg(tmp.path().join("r")));
    assert_code(&o, 2);
    assert!(stderr(&o).contains("shard directory"), "{}", stderr(&o));
}
