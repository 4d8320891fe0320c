//! `cargo xtask`: one entry point for project automation.
fn main() {
    println!("xtask: nothing yet");
}
