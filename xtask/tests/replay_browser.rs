//! The replay of report.html in a real browser (Debian's headless
//! Chromium, with the network disabled): the page's own script draws the
//! canvas, the tip's square is where the camera projects the logged tip
//! position (the simulator's forward kinematics, from the CSV log), and
//! scrubbing changes the pose. Skipped, saying so, where Chromium is not
//! installed (`.ci/run` installs it).

use std::path::{Path, PathBuf};
use std::process::Command;

const CHROMIUM: &str = "/usr/bin/chromium";

/// The test's part of the page: shows `ctc` alone, and for each frame of
/// `FRAMES` finds the tip's 8 x 8 square in the canvas's pixels (the only
/// place a 7 x 7 block of the run's colour fits: links are 5 px wide), and
/// writes each frame's projection of `EXPECTED`, the square's centre, the
/// count of drawn pixels and a hash of the pixels.
const HARNESS: &str = r##"<script>
(function () {
  const { R, canvas, ctx, run } = ctcAlone();
  const colour = [1, 3, 5].map((i) => parseInt(run.color.slice(i, i + 2), 16));
  const results = EXPECTED.map(([frame, x, y, z]) => {
    R.setFrame(frame);
    const [px, py] = R.project([x, y, z]);
    const { width, height } = canvas;
    const pixels = ctx.getImageData(0, 0, width, height).data;
    const ours = (u, v) => {
      const i = 4 * (v * width + u);
      return [0, 1, 2].every((c) => Math.abs(pixels[i + c] - colour[c]) <= 2);
    };
    let found = null;
    for (let v = 3; v < height - 3 && !found; v++) {
      for (let u = 3; u < width - 3 && !found; u++) {
        let block = true;
        for (let dv = -3; dv <= 3 && block; dv++) for (let du = -3; du <= 3 && block; du++) block = ours(u + du, v + dv);
        if (block) found = [u, v];
      }
    }
    let drawn = 0, hash = 0;
    for (let i = 0; i < pixels.length; i += 4) {
      if (pixels[i] < 250 || pixels[i + 1] < 250 || pixels[i + 2] < 250) drawn++;
      hash = (hash * 31 + pixels[i] + 7 * pixels[i + 1] + 13 * pixels[i + 2]) >>> 0;
    }
    return { frame, projected: [px, py], found, drawn, hash };
  });
  publish(results);
})();
</script>"##;

#[test]
fn the_replay_draws_the_logged_tip_where_the_camera_projects_it() {
    if chromium_missing() {
        return;
    }
    let (dir, out) = report("browser", &[]);
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    let csv = std::fs::read_to_string(out.join("ctc.csv")).unwrap();
    // The frames' times, from the page's data; the logged tip at each.
    let data = crate::cli::replay_data(&html);
    let ctc = data["runs"].as_array().unwrap().iter().find(|r| r["name"] == "ctc").unwrap();
    let times: Vec<f64> = ctc["t"].as_array().unwrap().iter().map(|t| t.as_f64().unwrap() / 1e3).collect();
    let rows = crate::cli::log_rows(&csv);
    let frames = [0, 10, 100, times.len() - 1];
    let expected: Vec<[f64; 4]> = frames
        .iter()
        .map(|&f| {
            let row = rows.iter().find(|r| (r[0] - times[f]).abs() < 5e-4).unwrap();
            [f as f64, row[17], row[18], 0.0]
        })
        .collect();
    let results = render(&html, &HARNESS.replace("EXPECTED", &format!("{expected:?}")), &dir);
    let mut hashes = Vec::new();
    for (r, frame) in results.as_array().unwrap().iter().zip(frames) {
        let at = |key: &str, i: usize| r[key][i].as_f64().unwrap_or(f64::NAN);
        assert!(r["drawn"].as_f64().unwrap() > 2000.0, "frame {frame}: {r}");
        let gap = (at("found", 0) - at("projected", 0)).hypot(at("found", 1) - at("projected", 1));
        assert!(gap <= 3.0, "frame {frame}: the tip's square {} px from the logged tip's projection: {r}", gap);
        hashes.push(r["hash"].as_u64().unwrap());
    }
    // Scrubbing changes the pose: every frame's pixels differ.
    hashes.sort_unstable();
    hashes.dedup();
    assert_eq!(hashes.len(), frames.len(), "{results}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Whether Chromium is missing (the test is then skipped, saying so).
fn chromium_missing() -> bool {
    let missing = !Path::new(CHROMIUM).is_file();
    if missing {
        eprintln!("SKIPPED: {CHROMIUM} is not installed (Debian's chromium package; .ci/run installs it)");
    }
    missing
}

/// What every harness has: `ctcAlone()` unticks every run but `ctc` and
/// gives the replay, its canvas, the canvas's context and `ctc`'s data;
/// `publish(value)` writes the results as JSON into `#replay-test`, for
/// [`render`] to read back.
const PUBLISH: &str = r##"<script>
function ctcAlone() {
  const R = window.cesmpcReplay;
  document.querySelectorAll("#replay-runs input").forEach((box, i) => {
    if (R.data.runs[i].name !== "ctc") box.click();
  });
  const canvas = document.getElementById("replay-canvas");
  return { R, canvas, ctx: canvas.getContext("2d"), run: R.data.runs.find((r) => r.name === "ctc") };
}
function publish(value) {
  const out = document.createElement("pre");
  out.id = "replay-test";
  out.textContent = JSON.stringify(value);
  document.body.append(out);
}
</script>"##;

/// A fresh folder for a test (`cesmpc-replay-NAME-PID` in the temporary
/// folder) and the output folder of `cargo xtask run ARGS` in it.
fn report(name: &str, args: &[&str]) -> (PathBuf, PathBuf) {
    let dir = std::env::temp_dir().join(format!("cesmpc-replay-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = dir.join("run");
    let workspace = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let run = Command::new(env!("CARGO_BIN_EXE_xtask"))
        .arg("run")
        .args(args)
        .args(["--out", out.to_str().unwrap()])
        .current_dir(&workspace)
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    (dir, out)
}

/// The test's part of the page of paper-urdf: shows `ctc` alone, and at
/// each frame of `FRAMES` reads the pixel 6 px to the side of the middle
/// of the second link (the skeleton's line is 5 px wide, the link's
/// cylinder about 19 px), with the shapes and then without them; and the
/// pixel and the marks' line at frame `LOST`, which the page's data lists as
/// lost (a pose that is not finite); and at frame `RING`, where the data
/// list the elbow at its speed limit, and at the next, where they do not,
/// the pixel on its ring and the marks' line.
const SOLIDS: &str = r##"<script>
(function () {
  const { R, canvas, ctx, run } = ctcAlone();
  const count = R.data.joints + 2;
  const point = (f, i) => [0, 1, 2].map((c) => run.points[3 * (f * count + i) + c] * R.data.unit);
  const side = (f) => {
    const [a, b] = [R.project(point(f, count - 2)), R.project(point(f, count - 1))];
    const length = Math.hypot(b[0] - a[0], b[1] - a[1]);
    const normal = [-(b[1] - a[1]) / length, (b[0] - a[0]) / length];
    return [0, 1].map((c) => Math.round((a[c] + b[c]) / 2 + 6 * normal[c]));
  };
  const read = (f) => {
    R.setFrame(f);
    const [u, v] = side(f);
    return Array.from(ctx.getImageData(u, v, 1, 1).data.slice(0, 3));
  };
  const shapes = FRAMES.map(read);
  const lostPixel = read(LOST);
  const lostLabel = document.getElementById("replay-marks").textContent;
  // The pixel 8 px from the elbow (the ring's radius) away from both its
  // links, and the marks' line.
  const ring = (f) => {
    R.setFrame(f);
    const [a, e, b] = [1, 2, 3].map((i) => R.project(point(f, i)));
    const away = [0, 1].map((c) => 2 * e[c] - a[c] - b[c]);
    const length = Math.hypot(...away);
    const [u, v] = [0, 1].map((c) => Math.round(e[c] + (8 * away[c]) / length));
    return {
      pixel: Array.from(ctx.getImageData(u, v, 1, 1).data.slice(0, 3)),
      label: document.getElementById("replay-marks").textContent,
    };
  };
  const ringed = ring(RING);
  const plain = ring(RING + 1);
  R.data.shapes.length = 0;
  const bare = FRAMES.map(read);
  publish({ colour: run.color, shapes, bare, lostPixel, lostLabel, ringed, plain });
})();
</script>"##;

/// The URDF's cylinders are drawn where the links are, turned with them:
/// beside the second link's line, the pixel is tinted by the cylinder in
/// the run's colour, and white once the shapes are taken away; a lost
/// frame draws nothing there and names the run in the line under the
/// controls; a joint listed at a limit is ringed in red and named there.
#[test]
fn the_urdf_solids_lost_poses_and_limit_rings_are_drawn() {
    if chromium_missing() {
        return;
    }
    let (dir, out) = report("solids", &["scenarios/paper-urdf.toml"]);
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    let frames = [0, 10, 100, 300];
    // ctc (the first run) has its frame 200 marked lost, as a diverged
    // run's pose would be, and its elbow at its speed limit at frame 150.
    assert!(html.contains("\"name\":\"ctc\""));
    let html = html.replacen("\"lost\":[]", "\"lost\":[200]", 1).replacen("\"limits\":[]", "\"limits\":[150,1,2]", 1);
    let harness = SOLIDS.replace("FRAMES", &format!("{frames:?}")).replace("LOST", "200").replace("RING", "150");
    let results = render(&html, &harness, &dir);
    let colour = results["colour"].as_str().unwrap();
    let rgb: Vec<i64> = (0..3).map(|c| i64::from_str_radix(&colour[1 + 2 * c..3 + 2 * c], 16).unwrap()).collect();
    for (i, frame) in frames.iter().enumerate() {
        let pixel = |key: &str| -> Vec<i64> { (0..3).map(|c| results[key][i][c].as_i64().unwrap()).collect() };
        let (with, without) = (pixel("shapes"), pixel("bare"));
        // Three tenths of the run's colour over white.
        let tint: Vec<f64> = rgb.iter().map(|&c| 255.0 - 0.3 * (255.0 - c as f64)).collect();
        let off = (0..3).map(|c| (with[c] as f64 - tint[c]).abs()).fold(0.0, f64::max);
        assert!(off <= 4.0, "frame {frame}: {with:?} beside the link, the cylinder's tint is {tint:?}");
        assert_eq!(without, [255, 255, 255], "frame {frame}: without the shapes");
    }
    // A lost frame draws no arm (nor its shapes), and the marks' line says so.
    assert_eq!(results["lostPixel"], serde_json::json!([255, 255, 255]), "{results}");
    assert_eq!(results["lostLabel"], "pose not finite: ctc", "{results}");
    // A joint at a limit is ringed in red (#e00000; the pixel is on the
    // ring's antialiased stroke, measured 226, 20, 20), and the marks'
    // line names the run, the joint and the limit; unlisted, neither.
    let ringed = &results["ringed"];
    let red: Vec<i64> = (0..3).map(|c| ringed["pixel"][c].as_i64().unwrap()).collect();
    assert!(red[0] >= 200 && red[1] <= 40 && red[2] <= 40, "the ring: {results}");
    assert_eq!(ringed["label"], "at or beyond a limit: ctc (joint 2 speed)", "{results}");
    let plain = &results["plain"];
    assert!(plain["pixel"][1].as_i64().unwrap() > 100, "no ring: {results}");
    assert_eq!(plain["label"], "", "{results}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Renders `html` with `harness` at the end of its body in headless
/// Chromium with the network closed (written into `dir`) and returns what
/// the harness published, checking that the page logged nothing to the
/// console.
fn render(html: &str, harness: &str, dir: &Path) -> serde_json::Value {
    let file = dir.join("replay-test.html");
    std::fs::write(&file, html.replace("</body>", &format!("{PUBLISH}\n{harness}\n</body>"))).unwrap();
    let browser = Command::new(CHROMIUM)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--proxy-server=127.0.0.1:9",
            "--host-resolver-rules=MAP * ~NOTFOUND",
            "--enable-logging=stderr",
            "--v=0",
            "--window-size=1300,1000",
        ])
        .arg(format!("--user-data-dir={}", dir.join("profile").display()))
        .arg("--dump-dom")
        .arg(format!("file://{}", file.display()))
        .output()
        .unwrap();
    let dom = String::from_utf8_lossy(&browser.stdout);
    let log = String::from_utf8_lossy(&browser.stderr);
    // Nothing logged, but Chromium's hint about the harness's own repeated
    // pixel readbacks.
    let console: Vec<&str> =
        log.lines().filter(|l| l.contains(":CONSOLE") && !l.contains("willReadFrequently")).collect();
    assert!(console.is_empty(), "the page logged: {console:#?}");
    let start = dom.find("<pre id=\"replay-test\">").expect("the harness ran") + "<pre id=\"replay-test\">".len();
    serde_json::from_str(&dom[start..start + dom[start..].find("</pre>").unwrap()])
        .unwrap_or_else(|e| panic!("{e}: {}", &dom[start..]))
}
