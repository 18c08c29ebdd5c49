//! Fuzz target `bag`: see `orchard_fuzz::harness::bag`.

fn main() {
    afl::fuzz!(|data: &[u8]| {
        let _ = orchard_fuzz::harness::bag(data);
    });
}
