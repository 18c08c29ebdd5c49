//! Fuzz target `ply`: see `orchard_fuzz::harness::ply`.

fn main() {
    afl::fuzz!(|data: &[u8]| {
        let _ = orchard_fuzz::harness::ply(data);
    });
}
