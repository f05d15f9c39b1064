//! The architecture's invariants (docs/ARCHITECTURE.md), held by reading the
//! sources: which module may name which, and where the contract types live.

use std::path::{Path, PathBuf};

fn sources(dir: &str) -> Vec<PathBuf> {
    fn walk(d: &Path, out: &mut Vec<PathBuf>) {
        for e in std::fs::read_dir(d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(&p, out);
            } else if p.extension().is_some_and(|x| x == "rs") {
                out.push(p);
            }
        }
    }
    let mut out = Vec::new();
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join(dir);
    if root.is_file() {
        return vec![root];
    }
    walk(&root, &mut out);
    out.sort();
    out
}

/// A file's code without comments and string literals (what names a module
/// in a doc comment or a message is not a dependency).
fn code(p: &Path) -> String {
    let text = std::fs::read_to_string(p).unwrap();
    let mut out = String::new();
    for line in text.lines() {
        let mut in_str = false;
        let mut prev = ' ';
        let mut kept = String::new();
        let chars: Vec<char> = line.chars().collect();
        let mut i = 0;
        while i < chars.len() {
            let c = chars[i];
            if !in_str && c == '/' && chars.get(i + 1) == Some(&'/') {
                break;
            }
            if c == '"' && prev != '\\' {
                in_str = !in_str;
            } else if !in_str {
                kept.push(c);
            }
            prev = if prev == '\\' && c == '\\' { ' ' } else { c };
            i += 1;
        }
        out.push_str(&kept);
        out.push('\n');
    }
    out
}

/// The top-level modules a file names through `crate::` (or `super::` out of
/// its own module is not used in this tree).
fn names(code: &str) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    let mut rest = code;
    while let Some(i) = rest.find("crate::") {
        rest = &rest[i + 7..];
        let m: String = rest
            .chars()
            .take_while(|c| c.is_ascii_alphanumeric() || *c == '_' || *c == ':' || *c == '{')
            .collect();
        // `crate::{a, b}` names several.
        if let Some(group) = m.strip_prefix('{') {
            let end = rest.find('}').unwrap_or(rest.len());
            for part in rest[1..end].split(',') {
                let w = part.trim().split("::").next().unwrap_or("").to_string();
                if !w.is_empty() {
                    out.push(w);
                }
            }
            let _ = group;
        } else {
            out.push(m.split("::").next().unwrap_or("").to_string());
        }
    }
    out.sort();
    out.dedup();
    out
}

/// Every file under `dir` names none of `banned` (top-level modules).
fn never_names(dir: &str, banned: &[&str]) {
    let mut bad = Vec::new();
    for p in sources(dir) {
        for n in names(&code(&p)) {
            if banned.contains(&n.as_str()) {
                bad.push(format!("{} names crate::{n}", p.display()));
            }
        }
    }
    assert!(
        bad.is_empty(),
        "imports against the data flow:\n{}",
        bad.join("\n")
    );
}

#[test]
fn physics_names_nothing_but_physics() {
    never_names(
        "src/physics",
        &[
            "analytic", "app", "case", "engine", "estimate", "geometry", "gpu", "io", "lang",
            "numerics", "report", "run", "validate",
        ],
    );
}

#[test]
fn the_engine_never_sees_the_case_or_what_comes_after_it() {
    for dir in ["src/engine", "src/gpu"] {
        never_names(
            dir,
            &[
                "analytic", "app", "estimate", "lang", "numerics", "report", "run", "validate",
            ],
        );
        for p in sources(dir) {
            let c = code(&p);
            let named = c
                .split(|ch: char| !(ch.is_ascii_alphanumeric() || ch == '_'))
                .any(|w| w == "Case");
            assert!(
                !named,
                "{} names `Case`: the engine gets Params and the particles",
                p.display()
            );
        }
    }
}

#[test]
fn geometry_asks_no_later_stage() {
    never_names(
        "src/geometry",
        &[
            "app", "gpu", "lang", "numerics", "report", "run", "validate",
        ],
    );
}

#[test]
fn the_initial_state_asks_no_later_stage() {
    // It reads frames (io) and the analytic estimate; the engine gets what it writes.
    never_names(
        "src/initial",
        &[
            "app", "engine", "gpu", "lang", "numerics", "report", "run", "validate",
        ],
    );
}

#[test]
fn the_run_and_the_outputs_never_reach_back_to_the_text_or_the_drivers() {
    never_names("src/run", &["app", "lang", "report", "validate"]);
    never_names("src/report", &["app", "lang", "validate"]);
    never_names(
        "src/io",
        &["app", "engine", "gpu", "lang", "report", "run", "validate"],
    );
}

#[test]
fn the_text_stage_never_names_the_run_or_its_outputs() {
    never_names("src/lang", &["app", "gpu", "report", "run", "validate"]);
    // The checker's expected accuracy reads the record through the one
    // time-mean statistic, not through the validation that writes the page.
    never_names(
        "src/accuracy.rs",
        &["app", "gpu", "lang", "report", "run", "validate"],
    );
    never_names(
        "src/timemean.rs",
        &[
            "accuracy",
            "analytic",
            "app",
            "case",
            "engine",
            "estimate",
            "geometry",
            "gpu",
            "initial",
            "io",
            "lang",
            "numerics",
            "physics",
            "reference",
            "report",
            "run",
            "validate",
        ],
    );
}

#[test]
fn the_backend_contract_lives_in_engine_mod() {
    let contract = [
        "trait Backend",
        "struct State",
        "struct StepInfo",
        "enum StepError",
        "struct Failure",
        "enum FailureReason",
        "struct Exchange",
        "struct Rates",
    ];
    let home = Path::new(env!("CARGO_MANIFEST_DIR")).join("src/engine/mod.rs");
    for item in contract {
        let places: Vec<PathBuf> = sources("src")
            .into_iter()
            .filter(|p| code(p).contains(&format!("pub {item} ")))
            .collect();
        assert_eq!(
            places,
            vec![home.clone()],
            "`{item}` must be defined once, in engine/mod.rs"
        );
    }
}

#[test]
fn the_reader_of_imports_sees_groups() {
    // The checks above are only as good as `names`: pin it on the forms used.
    let c = "use crate::{case, geometry::Domain};\nuse crate::engine::Params;\nlet x = crate::io::format::num(1.0);";
    assert_eq!(names(c), ["case", "engine", "geometry", "io"]);
    // A module named in a comment or a string is not a dependency.
    let c = code(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/architecture.rs")
            .as_path(),
    );
    assert!(!c.contains("crate::{case, geometry"));
}

#[test]
fn every_source_path_the_docs_name_exists() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut docs = vec![root.join("README.md"), root.join("grammar/chan.pest")];
    for e in std::fs::read_dir(root.join("docs")).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "md") {
            docs.push(p);
        }
    }
    let mut missing = Vec::new();
    for d in docs {
        let text = std::fs::read_to_string(&d).unwrap();
        for (i, _) in text.match_indices("src/") {
            // Only where a path starts (not `tests/src/…` or a word ending in src).
            if i > 0 && text.as_bytes()[i - 1].is_ascii_alphanumeric() {
                continue;
            }
            let path: String = text[i..]
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '/' | '.'))
                .collect();
            let path = path.trim_end_matches(['.', '/']);
            if !root.join(path).exists() {
                missing.push(format!("{}: {path}", d.display()));
            }
        }
    }
    assert!(
        missing.is_empty(),
        "the docs name sources that do not exist:\n{}",
        missing.join("\n")
    );
}

/// A sweep's chain (each point from the last frame of the one before) is
/// one rule: only `app::chain` asks whether a sweep chains or gives a point
/// its chained start; `chan run` and `chan validate` run sweeps through it.
#[test]
fn a_sweeps_chain_lives_in_app_chain() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    for p in sources("src") {
        let rel = p.strip_prefix(root).unwrap().to_string_lossy().into_owned();
        if rel == "src/app/chain.rs" || rel == "src/app/pipeline.rs" {
            continue;
        }
        let c = code(&p);
        for rule in ["sweep_chains(", "pipeline::chain("] {
            assert!(!c.contains(rule), "{rel} calls {rule}: use app::chain");
        }
    }
    for user in ["src/main.rs", "src/validate/mod.rs"] {
        let c = code(&root.join(user));
        assert!(
            c.contains("chain::run("),
            "{user} runs sweeps through app::chain"
        );
    }
}
