//! The tables in docs/ that the tool prints itself stay as it prints them:
//! docs/parameters.md holds `rovvision params --markdown` and
//! docs/method.md `rovvision departures --markdown`. After changing a
//! declaration, regenerate them with `scripts/regen-docs.sh`.

mod common;

fn printed(args: &[&str]) -> String {
    let o = common::run(args);
    assert!(o.status.success(), "{args:?}: {}", common::stderr(&o));
    String::from_utf8(o.stdout).expect("UTF-8")
}

fn doc(name: &str) -> String {
    std::fs::read_to_string(common::repo().join("docs").join(name)).expect("doc exists")
}

#[test]
fn parameter_table_in_the_docs_is_the_declared_one() {
    let table = printed(&["params", "--markdown"]);
    assert!(table.lines().count() > 40, "{table}");
    assert!(
        doc("parameters.md").contains(&table),
        "docs/parameters.md is out of date: run scripts/regen-docs.sh"
    );
}

#[test]
fn departure_table_in_the_docs_is_the_declared_one() {
    let table = printed(&["departures", "--markdown"]);
    assert!(
        doc("method.md").contains(&table),
        "docs/method.md's departure table is out of date: run scripts/regen-docs.sh"
    );
}
