//! The binary explains itself (and this test makes `cargo test` build it for tests/).

use std::process::Command;

#[test]
fn help_lists_the_subcommands() {
    let out = Command::new(env!("CARGO_BIN_EXE_recorder"))
        .arg("--help")
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for word in ["salvage", "plot", "--run", "--out"] {
        assert!(text.contains(word), "missing {word} in:\n{text}");
    }
}
