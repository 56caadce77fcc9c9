//! `uavbeam` — ground-station binary.
fn main() {
    println!("uavbeam {}", env!("CARGO_PKG_VERSION"));
}
