//! bridge binary (being written).
fn main() {}
