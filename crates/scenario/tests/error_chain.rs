//! A scenario error keeps what caused it: `Error::source()` leads from the
//! scenario's error down to the system's, the TOML parser's, the XML
//! parser's or a component's, and no message in the chain repeats the
//! message of its source (the whole reads once with `ErrorChain`).

use std::error::Error;

use cesmpc_scenario::{BuildError, ErrorChain, Scenario, ScenarioError, SyntaxError};

use crate::scenarios::default_text;

/// The errors of the chain from `e`, outermost first.
fn chain<'a>(e: &'a (dyn Error + 'static)) -> Vec<&'a (dyn Error + 'static)> {
    let mut links = vec![e];
    let mut next = e.source();
    while let Some(e) = next {
        links.push(e);
        next = e.source();
    }
    links
}

/// No message contains its source's: each says only its own part.
fn assert_each_message_once(e: &(dyn Error + 'static)) {
    let links = chain(e);
    for pair in links.windows(2) {
        let (outer, inner) = (pair[0].to_string(), pair[1].to_string());
        assert!(!outer.contains(&inner), "`{outer}` repeats its source `{inner}`");
    }
}

fn folder(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("cesmpc-error-chain-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a temporary folder");
    dir
}

/// The line (from 1) of the first line of `text` that starts with `start`.
fn line_of(text: &str, start: &str) -> usize {
    text.lines().position(|l| l.starts_with(start)).expect("the line") + 1
}

/// A file that cannot be read: the chain ends at the system's error.
#[test]
fn an_unreadable_scenario_leads_to_the_io_error() {
    let e = Scenario::load(std::path::Path::new("/nonexistent/scenario.toml")).expect_err("no such file");
    assert!(matches!(e, ScenarioError::Io { .. }));
    let last = *chain(&e).last().expect("a chain");
    let io = last.downcast_ref::<std::io::Error>().expect("the chain ends at the io error");
    assert_eq!(io.kind(), std::io::ErrorKind::NotFound);
    assert_each_message_once(&e);
    assert!(ErrorChain(&e).to_string().starts_with("cannot read scenario `/nonexistent/scenario.toml`: "));
}

/// Text that is not TOML, and a key the schema does not have: the chain
/// ends at the TOML parser's error, which has the line and column (of the
/// value, or of the `[arm]` table the parser reads whole).
#[test]
fn a_scenario_that_does_not_parse_leads_to_the_parsers_error() {
    let text = default_text();
    let (m1, arm) = (line_of(&text, "m1 = "), line_of(&text, "[arm]"));
    for (text, line) in
        [(text.replacen("m1 = 1.0", "m1 = ", 1), m1), (text.replacen("m1 = 1.0", "mass1 = 1.0", 1), arm)]
    {
        let e = Scenario::from_toml(&text, "chain.toml").expect_err("refused");
        let parser = chain(&e)
            .into_iter()
            .find_map(|e| e.downcast_ref::<SyntaxError>())
            .expect("the parser's error in the chain");
        let SyntaxError::Toml(toml) = parser else { panic!("a TOML error: {parser:?}") };
        assert!(toml.span().is_some(), "located: {toml}");
        assert!(ErrorChain(&e).to_string().contains(&format!("line {line}")), "{}", ErrorChain(&e));
        assert_each_message_once(&e);
    }
}

/// A misspelt key of a controller table (read whole by the parser) is
/// placed at the key, its cause the parser's error.
#[test]
fn a_controller_key_is_placed_at_the_key() {
    let text = default_text().replacen("kd = 20", "kd = 20\nkpp = 1", 1);
    let e = Scenario::from_toml(&text, "chain.toml").expect_err("refused");
    let ScenarioError::Parse { context, location, .. } = &e else { panic!("{e:?}") };
    assert_eq!(context.to_string(), "controller.ctc.kpp");
    assert_eq!(location.map(|l| l.line as usize), Some(line_of(&text, "kpp")), "{}", ErrorChain(&e));
    assert!(chain(&e).iter().any(|e| e.downcast_ref::<SyntaxError>().is_some()));
    assert_each_message_once(&e);
}

/// A URDF file that is not XML: scenario, then the URDF's refusal, then
/// the located parse error, then the XML parser's own.
#[test]
fn a_broken_urdf_leads_to_the_xml_parsers_error() {
    let dir = folder("urdf");
    std::fs::write(dir.join("broken.urdf"), "<robot name=\"r\">\n  <link name=\"a\">\n</robot>\n").expect("written");
    let text = default_text();
    let (arm, after) = (text.find("[arm]").expect("[arm]"), text.find("[plant]").expect("[plant]"));
    let urdf_arm = "[arm]\nmodel = \"urdf\"\nfile = \"broken.urdf\"\nbase = \"a\"\ntip = \"b\"\n\n";
    let text = format!("{}{urdf_arm}{}", &text[..arm], &text[after..]);
    std::fs::write(dir.join("scenario.toml"), text).expect("written");
    let e = Scenario::load(&dir.join("scenario.toml")).expect_err("refused");
    let links = chain(&e);
    let urdf = links.iter().find_map(|e| e.downcast_ref::<BuildError>());
    assert!(matches!(urdf, Some(BuildError::Urdf(_))), "{}", ErrorChain(&e));
    let located = links
        .iter()
        .find_map(|e| e.downcast_ref::<cesmpc_urdf::ParseError>())
        .expect("the located parse error in the chain");
    assert!(located.to_string().starts_with("line 3, column "), "{located}");
    assert!(located.source().is_some(), "the XML parser's error under it");
    assert_each_message_once(&e);
    std::fs::remove_dir_all(dir).ok();
}

/// A scenario that parses but cannot be built: the component's typed
/// error (here the reference's, on an unreachable path, and the model's
/// under it) is in the chain, each message once.
#[test]
fn a_build_error_leads_to_the_components_error() {
    let text = default_text().replacen("radius = 0.1", "radius = 0.5", 1);
    let e = Scenario::from_toml(&text, "chain.toml").expect("valid").build().expect_err("out of reach");
    let links = chain(&e);
    assert!(links.iter().any(|e| e.downcast_ref::<cesmpc_model::ModelError>().is_some()), "{}", ErrorChain(&e));
    assert!(links.len() >= 3, "scenario, reference, model: {}", ErrorChain(&e));
    assert_each_message_once(&e);
}
