//! Fuzz target `las`: see `orchard_fuzz::harness::las`.

fn main() {
    afl::fuzz!(|data: &[u8]| {
        let _ = orchard_fuzz::harness::las(data);
    });
}
