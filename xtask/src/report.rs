//! `report.html`: one self-contained page per output folder (a run, a
//! sweep, the reproduction) with its tables, its figures as inline SVG, the
//! input it ran and a stamp of the commit, the machine and the time. It
//! needs no network and no other file.

use std::fmt::Write;
use std::time::{SystemTime, UNIX_EPOCH};

use crate::table::{Table, escape};

/// What the page shows, in order. Figures are borrowed: their SVG text is
/// large, and it is already held by whoever wrote the files.
pub enum Block<'a> {
    /// A section heading.
    Heading(String),
    /// A paragraph of plain text (escaped).
    Paragraph(String),
    /// A table.
    Table(Table),
    /// A figure: its name (the file stem of its SVG and PNG) and SVG text.
    Figure { name: &'a str, svg: &'a str },
    /// Preformatted text under a heading (e.g. the scenario file).
    Text { title: String, text: String },
    /// The replay's section, written whole ([`cesmpc_replay::section`]).
    Replay(String),
}

/// Where and when an output was made.
pub struct Stamp {
    pub command: String,
    pub commit: String,
    pub machine: String,
    pub time: String,
}

impl Stamp {
    /// The stamp of this process: its command line, the commit of the
    /// checkout it was built from (marked when the tree has changes;
    /// "unknown" when that checkout is gone), the
    /// CPU and core count, and the time (UTC).
    pub fn here() -> Self {
        let args: Vec<String> = std::env::args().skip(1).collect();
        let commit = git_revision();
        let dirty = git(&["status", "--porcelain", "--untracked-files=no"]).is_some_and(|s| !s.is_empty());
        let cpu = std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(|s| {
                s.lines()
                    .find(|l| l.starts_with("model name"))
                    .and_then(|l| l.split(':').nth(1))
                    .map(|m| m.trim().to_owned())
            })
            .unwrap_or_else(|| std::env::consts::ARCH.to_owned());
        let cores = std::thread::available_parallelism().map_or(1, usize::from);
        Self {
            command: format!("cargo xtask {}", args.join(" ")),
            commit: if dirty { format!("{commit} (with uncommitted changes)") } else { commit },
            machine: format!("{cpu}, {cores} cores, {}, host {}", std::env::consts::OS, host()),
            time: utc(SystemTime::now()),
        }
    }
}

/// The output of `git args` in the checkout this program was built from
/// (not the folder it runs in), if it succeeds.
fn git(args: &[&str]) -> Option<String> {
    std::process::Command::new("git")
        .arg("-C")
        .arg(env!("CARGO_MANIFEST_DIR"))
        .args(args)
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_owned())
}

/// The commit of the checkout this program was built from, or "unknown".
pub(crate) fn git_revision() -> String {
    git(&["rev-parse", "HEAD"]).unwrap_or_else(|| "unknown".into())
}

/// The machine's host name, or "unknown".
pub(crate) fn host() -> String {
    std::fs::read_to_string("/etc/hostname").map(|h| h.trim().to_owned()).unwrap_or_else(|_| "unknown".into())
}

/// `t` as `YYYY-MM-DDTHH:MM:SSZ`.
pub(crate) fn utc(t: SystemTime) -> String {
    let secs = t.duration_since(UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
    let (days, rem) = (secs / 86_400, secs % 86_400);
    // Civil date from days since 1970-01-01 (H. Hinnant's algorithm).
    let z = days as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!("{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z", rem / 3600, rem % 3600 / 60, rem % 60)
}

const STYLE: &str = "body{font-family:sans-serif;max-width:1300px;margin:2em auto;padding:0 1em;color:#222;line-height:1.4}\
h1{font-size:1.6em}h2{font-size:1.25em;margin-top:2em;border-bottom:1px solid #ccc}\
table{border-collapse:collapse;margin:1em 0;font-size:0.9em}caption{text-align:left;font-weight:bold;padding:0.3em 0}\
th,td{border:1px solid #ccc;padding:0.2em 0.6em;text-align:right}td.violation{background:#fde0dc;color:#a40000;font-weight:bold}tbody th{text-align:left}thead th{background:#f2f2f2}\
figure{margin:1.5em 0}figure svg{max-width:100%;height:auto;border:1px solid #eee}figcaption{color:#555;font-size:0.9em}\
pre{background:#f6f6f6;padding:0.8em;overflow-x:auto;font-size:0.85em}.stamp{color:#555;font-size:0.9em}";

/// The page: `title`, the stamp, then the blocks.
pub fn page(title: &str, blocks: &[Block<'_>], stamp: &Stamp) -> String {
    let mut s = format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{0}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n<h1>{0}</h1>\n",
        escape(title)
    );
    let _ = writeln!(
        s,
        "<p class=\"stamp\" id=\"stamp\">Made by <code>{}</code> at commit <code>{}</code> on {}, {}.</p>",
        escape(&stamp.command),
        escape(&stamp.commit),
        escape(&stamp.machine),
        escape(&stamp.time)
    );
    for block in blocks {
        match block {
            Block::Heading(h) => {
                let _ = writeln!(s, "<h2>{}</h2>", escape(h));
            }
            Block::Paragraph(p) => {
                let _ = writeln!(s, "<p>{}</p>", escape(p));
            }
            Block::Table(t) => s.push_str(&t.html()),
            Block::Figure { name, svg } => {
                let _ = write!(
                    s,
                    "<figure id=\"{0}\">\n{1}\n<figcaption>{0}.svg (also {0}.png in this folder)</figcaption>\n</figure>\n",
                    escape(name),
                    strip_xml_declaration(svg)
                );
            }
            Block::Text { title, text } => {
                let _ = writeln!(s, "<h2>{}</h2>\n<pre>{}</pre>", escape(title), escape(text));
            }
            Block::Replay(section) => s.push_str(section),
        }
    }
    s.push_str("</body>\n</html>\n");
    s
}

/// SVG text without an XML declaration (not allowed inside HTML).
fn strip_xml_declaration(svg: &str) -> &str {
    match svg.strip_prefix("<?xml") {
        Some(rest) => rest.split_once("?>").map_or(svg, |(_, body)| body.trim_start()),
        None => svg,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_page_is_self_contained_and_escapes_text() {
        let table = Table::new("t <1>", &["controller", "x [mm]"], vec![vec!["a&b".into(), "1.0".into()]]);
        let stamp = Stamp { command: "c".into(), commit: "abc".into(), machine: "m".into(), time: "now".into() };
        let blocks = [
            Block::Heading("h".into()),
            Block::Paragraph("1 < 2".into()),
            Block::Table(table),
            Block::Figure { name: "path", svg: "<?xml version=\"1.0\"?>\n<svg></svg>" },
            Block::Text { title: "scenario".into(), text: "name = \"<x>\"".into() },
        ];
        let html = page("run", &blocks, &stamp);
        assert!(html.starts_with("<!DOCTYPE html>") && html.ends_with("</html>\n"));
        assert!(html.contains("<p>1 &lt; 2</p>") && html.contains("<th>a&amp;b</th>") && html.contains("t &lt;1&gt;"));
        assert!(html.contains("<figure id=\"path\">\n<svg></svg>") && !html.contains("<?xml"));
        assert!(html.contains("name = &quot;&lt;x&gt;&quot;"));
        for external in ["src=", "href=", "http://", "https://"] {
            assert!(!html.contains(external), "{external}");
        }
    }

    #[test]
    fn the_date_is_civil() {
        assert_eq!(utc(UNIX_EPOCH), "1970-01-01T00:00:00Z");
        let leap = UNIX_EPOCH + std::time::Duration::from_secs(951_782_400 + 3661);
        assert_eq!(utc(leap), "2000-02-29T01:01:01Z");
    }
}
