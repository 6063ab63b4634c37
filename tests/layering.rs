//! The layering rules of docs/architecture.md, checked on the source: the
//! image helpers know no stage, each stage imports only earlier stages
//! (in the order of `stages::ORDER`), and a stage outside its tests
//! takes its own parameter group, never the whole `Params`.

use std::fs;
use std::path::PathBuf;

fn src(path: &str) -> String {
    let file = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("src")
        .join(path);
    fs::read_to_string(&file).unwrap_or_else(|e| panic!("{}: {e}", file.display()))
}

/// The stage modules in the order the pipeline runs them; every module
/// of src/stages/ is in it.
fn stage_order() -> Vec<String> {
    let order: Vec<String> = rovvision::stages::ORDER
        .iter()
        .map(|s| s.to_string())
        .collect();
    let mut declared: Vec<String> = src("stages/mod.rs")
        .lines()
        .filter_map(|l| l.strip_prefix("pub mod "))
        .map(|l| l.trim_end_matches(';').to_string())
        .collect();
    let mut sorted = order.clone();
    sorted.sort();
    declared.sort();
    assert_eq!(sorted, declared, "stages::ORDER lists every stage once");
    order
}

/// The code of a file before its test module.
fn without_tests(text: &str) -> &str {
    text.split("#[cfg(test)]").next().unwrap_or(text)
}

/// The stages a file's text names through `super::X` or `crate::stages::X`.
fn stages_named(text: &str, stages: &[String]) -> Vec<String> {
    stages
        .iter()
        .filter(|s| {
            text.contains(&format!("super::{s}::"))
                || text.contains(&format!("super::{s}::{{"))
                || text.contains(&format!("crate::stages::{s}::"))
                || text.contains(&format!("stages::{s}::{{"))
        })
        .cloned()
        .collect()
}

#[test]
fn no_stage_imports_a_later_stage() {
    let order = stage_order();
    assert!(order.len() >= 10, "stages: {order:?}");
    for (i, stage) in order.iter().enumerate() {
        let text = src(&format!("stages/{stage}.rs"));
        for used in stages_named(&text, &order) {
            let j = order.iter().position(|s| *s == used).unwrap();
            assert!(
                j <= i,
                "stage {stage} uses {used}, which runs after it (stages::ORDER)"
            );
        }
    }
}

#[test]
fn image_helpers_know_no_stage_and_no_parameters() {
    for name in ["border", "components", "filters", "grain", "histogram"] {
        let text = src(&format!("imaging/{name}.rs"));
        assert!(
            !text.contains("crate::stages"),
            "imaging/{name} uses a stage"
        );
        assert!(
            !text.contains("crate::params"),
            "imaging/{name} uses params"
        );
        assert!(
            !text.contains("crate::pipeline"),
            "imaging/{name} uses the pipeline"
        );
    }
}

#[test]
fn stages_take_their_own_parameter_group_only() {
    for stage in stage_order() {
        let text = src(&format!("stages/{stage}.rs"));
        let code = without_tests(&text);
        assert!(
            !code.contains("crate::pipeline"),
            "stage {stage} uses the pipeline"
        );
        for import in code.lines().filter(|l| l.starts_with("use crate::params")) {
            let whole = import
                .split(|c: char| !c.is_alphanumeric() && c != '_')
                .any(|w| w == "Params" || w == "FrameSizes");
            assert!(!whole, "stage {stage} takes all parameters: {import}");
        }
        assert!(
            !text.contains("thesis_method"),
            "stage {stage} tests thesis_method; use a named departure"
        );
    }
}
